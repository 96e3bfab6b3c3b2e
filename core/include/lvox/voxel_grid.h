// A dense scalar voxel grid (Hounsfield units) with trilinear lookup.
//
// Voxel (i, j, k) has its centre at voxel coordinates (i, j, k); x is the fastest axis in memory.
// The grid covers [-0.5, n - 0.5] on each axis (cell-centred, as DICOM positions are voxel centres).
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <vector>

#include "lvox/content_hash.h"
#include "lvox/ray.h"

namespace lvox {

enum class VoxelType { Int16, Float32 };

class VoxelGrid {
  public:
    VoxelGrid() = default;

    // Wraps memory owned elsewhere; `owner` keeps it alive (no copy of large scans).
    VoxelGrid(VoxelType type, const void *data, int nx, int ny, int nz, std::shared_ptr<const void> owner);
    // Owns a copy of float data (convenient for tests and small synthetic volumes).
    static VoxelGrid from_floats(std::vector<float> values, int nx, int ny, int nz);

    int nx() const { return nx_; }
    int ny() const { return ny_; }
    int nz() const { return nz_; }
    VoxelType type() const { return type_; }
    size_t voxel_count() const { return size_t(nx_) * ny_ * nz_; }
    size_t bytes() const { return voxel_count() * (type_ == VoxelType::Int16 ? 2 : 4); }
    void hash(ContentHasher &h) const {
        h.value(type_);
        h.value(nx_);
        h.value(ny_);
        h.value(nz_);
        if (data_) h.bytes(data_, bytes());
    }

    float at(int i, int j, int k) const {
        size_t idx = (size_t(k) * ny_ + j) * nx_ + i;
        return type_ == VoxelType::Int16 ? float(static_cast<const int16_t *>(data_)[idx])
                                         : static_cast<const float *>(data_)[idx];
    }

    // Trilinear interpolation at voxel coordinates p, clamped to the outermost voxel centres.
    float lookup(const Vec3f &p) const;

    // Box covered by the grid in voxel coordinates.
    Bounds3f voxel_bounds() const {
        Bounds3f b;
        b.lo = Vec3f(-0.5f);
        b.hi = Vec3f(nx_ - 0.5f, ny_ - 0.5f, nz_ - 0.5f);
        return b;
    }

    // Min and max over voxels [i0, i1] x [j0, j1] x [k0, k1] (inclusive, clamped to the grid).
    void range(int i0, int i1, int j0, int j1, int k0, int k1, float &vmin, float &vmax) const;

  private:
    VoxelType type_ = VoxelType::Float32;
    const void *data_ = nullptr;
    int nx_ = 0, ny_ = 0, nz_ = 0;
    std::shared_ptr<const void> owner_;
};

}  // namespace lvox
