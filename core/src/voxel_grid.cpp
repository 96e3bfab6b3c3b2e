#include "lvox/voxel_grid.h"

#include <algorithm>
#include <cmath>

namespace lvox {

VoxelGrid::VoxelGrid(VoxelType type, const void *data, int nx, int ny, int nz, std::shared_ptr<const void> owner)
    : type_(type), data_(data), nx_(nx), ny_(ny), nz_(nz), owner_(std::move(owner)) {
    if (nx <= 0 || ny <= 0 || nz <= 0) throw std::invalid_argument("voxel grid dimensions must be positive");
    if (!data) throw std::invalid_argument("voxel grid data is null");
}

VoxelGrid VoxelGrid::from_floats(std::vector<float> values, int nx, int ny, int nz) {
    if (values.size() != size_t(nx) * ny * nz) throw std::invalid_argument("voxel count does not match dimensions");
    auto storage = std::make_shared<std::vector<float>>(std::move(values));
    const void *ptr = storage->data();
    return VoxelGrid(VoxelType::Float32, ptr, nx, ny, nz, std::shared_ptr<const void>(storage, ptr));
}

float VoxelGrid::lookup(const Vec3f &p) const {
    // Clamp to the outermost centres: the half voxel at the border holds the border value.
    float x = std::clamp(p.x, 0.0f, float(nx_ - 1));
    float y = std::clamp(p.y, 0.0f, float(ny_ - 1));
    float z = std::clamp(p.z, 0.0f, float(nz_ - 1));
    int i0 = std::min(int(x), nx_ - 1), j0 = std::min(int(y), ny_ - 1), k0 = std::min(int(z), nz_ - 1);
    int i1 = std::min(i0 + 1, nx_ - 1), j1 = std::min(j0 + 1, ny_ - 1), k1 = std::min(k0 + 1, nz_ - 1);
    float fx = x - float(i0), fy = y - float(j0), fz = z - float(k0);
    auto lerp = [](float a, float b, float t) { return a + t * (b - a); };
    float c00 = lerp(at(i0, j0, k0), at(i1, j0, k0), fx);
    float c10 = lerp(at(i0, j1, k0), at(i1, j1, k0), fx);
    float c01 = lerp(at(i0, j0, k1), at(i1, j0, k1), fx);
    float c11 = lerp(at(i0, j1, k1), at(i1, j1, k1), fx);
    return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

void VoxelGrid::range(int i0, int i1, int j0, int j1, int k0, int k1, float &vmin, float &vmax) const {
    i0 = std::max(i0, 0); j0 = std::max(j0, 0); k0 = std::max(k0, 0);
    i1 = std::min(i1, nx_ - 1); j1 = std::min(j1, ny_ - 1); k1 = std::min(k1, nz_ - 1);
    vmin = kInfinity;
    vmax = -kInfinity;
    for (int k = k0; k <= k1; ++k)
        for (int j = j0; j <= j1; ++j)
            for (int i = i0; i <= i1; ++i) {
                float v = at(i, j, k);
                vmin = std::min(vmin, v);
                vmax = std::max(vmax, v);
            }
}

}  // namespace lvox
