// A coarse grid of upper bounds of sigma_t (over all RGB channels) over blocks of voxels, for empty-space skipping
// (ray marching, delta and ratio tracking). Traversed with a 3D DDA (Amanatides & Woo 1987). Each block also keeps
// a lower bound (its floor), with which the point cloud finds media buried deep inside dense ones.
#pragma once

#include <vector>

#include "lvox/transfer_function.h"
#include "lvox/voxel_grid.h"

namespace lvox {

class MajorantGrid {
  public:
    MajorantGrid() = default;
    // Blocks of `block_size`^3 voxels. Each block's bound covers the voxels whose trilinear
    // footprint reaches into the block (one voxel of border), so it is a true upper bound.
    // `coarser`, when given, is a grid of the same voxels whose block size is a multiple of this one's:
    // blocks inside its empty blocks are empty without reading their voxels.
    MajorantGrid(const VoxelGrid &grid, const TransferFunction &tf, int block_size = 8,
                 const MajorantGrid *coarser = nullptr);

    int block_size() const { return block_; }
    int bx() const { return bx_; }
    int by() const { return by_; }
    int bz() const { return bz_; }
    float at(int i, int j, int k) const { return sigma_max_[(size_t(k) * by_ + j) * bx_ + i]; }
    // Lower bound of sigma_t (every RGB channel) over block (i, j, k), within the grid.
    float floor_at(int i, int j, int k) const { return sigma_min_[(size_t(k) * by_ + j) * bx_ + i]; }
    float max_value() const { return global_max_; }
    size_t bytes() const { return (sigma_max_.capacity() + sigma_min_.capacity()) * sizeof(float); }
    size_t empty_blocks() const;

    // Calls f(t0, t1, sigma_maj) for consecutive pieces of the voxel-space ray within [tmin, tmax]
    // in order of increasing t; stops early when f returns false.
    template <typename F>
    void traverse(const Ray &voxel_ray, float tmin, float tmax, F &&f) const;

    // Block-space bounds: block b covers voxel coordinates [b*B - 0.5, (b+1)*B - 0.5].
    Bounds3f voxel_bounds() const { return bounds_; }

  private:
    int block_ = 8, bx_ = 0, by_ = 0, bz_ = 0;
    Bounds3f bounds_;
    std::vector<float> sigma_max_, sigma_min_;
    float global_max_ = 0.0f;
};

template <typename F>
void MajorantGrid::traverse(const Ray &ray, float tmin, float tmax, F &&f) const {
    if (sigma_max_.empty()) return;
    Vec3f inv_d = safe_inverse(ray.d);
    float t0, t1;
    if (!bounds_.intersect(ray.o, inv_d, tmin, tmax, t0, t1)) return;
    if (!(t1 > t0)) return;

    // Set up the DDA in block coordinates: block index = floor((p + 0.5) / B).
    const float inv_b = 1.0f / float(block_);
    const int dims[3] = {bx_, by_, bz_};
    int cell[3], step[3];
    float t_next[3], t_delta[3];
    Vec3f p = ray.at(t0);
    for (int a = 0; a < 3; ++a) {
        float c = (p[a] + 0.5f) * inv_b;
        cell[a] = std::clamp(int(std::floor(c)), 0, dims[a] - 1);
        if (ray.d[a] > 0) {
            step[a] = 1;
            float boundary = float(cell[a] + 1) * float(block_) - 0.5f;
            t_next[a] = t0 + (boundary - p[a]) * inv_d[a];
            t_delta[a] = float(block_) * inv_d[a];
        } else if (ray.d[a] < 0) {
            step[a] = -1;
            float boundary = float(cell[a]) * float(block_) - 0.5f;
            t_next[a] = t0 + (boundary - p[a]) * inv_d[a];
            t_delta[a] = -float(block_) * inv_d[a];
        } else {
            step[a] = 0;
            t_next[a] = kInfinity;
            t_delta[a] = kInfinity;
        }
    }

    // Walk the blocks, reporting each piece of the ray with its block's bound.
    float t = t0;
    while (t < t1) {
        int axis = (t_next[0] < t_next[1]) ? (t_next[0] < t_next[2] ? 0 : 2) : (t_next[1] < t_next[2] ? 1 : 2);
        float t_exit = std::min(t_next[axis], t1);
        if (t_exit > t) {
            if (!f(t, t_exit, at(cell[0], cell[1], cell[2]))) return;
            t = t_exit;
        }
        if (t_next[axis] >= t1) return;
        cell[axis] += step[axis];
        if (cell[axis] < 0 || cell[axis] >= dims[axis]) return;
        t_next[axis] += t_delta[axis];
    }
}

}  // namespace lvox
