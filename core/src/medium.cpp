#include "lvox/medium.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace lvox {

AlbedoGrid AlbedoGrid::from_floats(std::vector<float> values, int nx, int ny, int nz) {
    if (nx <= 0 || ny <= 0 || nz <= 0) throw std::invalid_argument("albedo grid dimensions must be positive");
    if (values.size() != size_t(nx) * ny * nz * 3)
        throw std::invalid_argument("albedo grid value count does not match its dimensions (3 per voxel)");
    auto storage = std::make_shared<std::vector<float>>(std::move(values));
    AlbedoGrid g;
    g.data = storage->data();
    g.nx = nx, g.ny = ny, g.nz = nz;
    g.owner = std::shared_ptr<const void>(storage, g.data);
    return g;
}

RGB AlbedoGrid::lookup(const Vec3f &p) const {
    // The same clamping and weights as VoxelGrid::lookup, per channel.
    float x = std::clamp(p.x, 0.0f, float(nx - 1));
    float y = std::clamp(p.y, 0.0f, float(ny - 1));
    float z = std::clamp(p.z, 0.0f, float(nz - 1));
    int i0 = std::min(int(x), nx - 1), j0 = std::min(int(y), ny - 1), k0 = std::min(int(z), nz - 1);
    int i1 = std::min(i0 + 1, nx - 1), j1 = std::min(j0 + 1, ny - 1), k1 = std::min(k0 + 1, nz - 1);
    float fx = x - float(i0), fy = y - float(j0), fz = z - float(k0);
    auto lerp = [](const RGB &a, const RGB &b, float t) { return a + (b - a) * t; };
    RGB c00 = lerp(at(i0, j0, k0), at(i1, j0, k0), fx);
    RGB c10 = lerp(at(i0, j1, k0), at(i1, j1, k0), fx);
    RGB c01 = lerp(at(i0, j0, k1), at(i1, j0, k1), fx);
    RGB c11 = lerp(at(i0, j1, k1), at(i1, j1, k1), fx);
    return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

GridMedium::GridMedium(VoxelGrid grid, TransferFunction tf, const Transform &world_from_voxel, float phase_g,
                       int majorant_block, const std::vector<ClipPlane> &clip, AlbedoGrid albedo)
    : grid_(std::move(grid)), tf_(std::move(tf)), world_from_voxel_(world_from_voxel), g_(phase_g),
      albedo_(std::move(albedo)) {
    if (!world_from_voxel.is_affine())
        throw std::invalid_argument("world_from_voxel must be affine (last row 0 0 0 1)");
    for (double v : world_from_voxel.m)
        if (!std::isfinite(v)) throw std::invalid_argument("world_from_voxel has non-finite entries");
    // Singular relative to the axes' lengths (a 0.01 mm grid is fine; collapsed axes are not), the
    // same rule as lvox.volume.world_from_voxel_problem.
    double steps = 1.0;
    for (int c = 0; c < 3; ++c) {
        const auto &m = world_from_voxel.m;
        double len = std::sqrt(m[c] * m[c] + m[4 + c] * m[4 + c] + m[8 + c] * m[8 + c]);
        if (!(len > 1e-6)) throw std::invalid_argument("world_from_voxel is singular (zero voxel size or collapsed axes)");
        steps *= len;
    }
    if (!(std::fabs(world_from_voxel.determinant3()) >= 1e-9 * steps))
        throw std::invalid_argument("world_from_voxel is singular (zero voxel size or collapsed axes)");
    if (!(phase_g > -1.0f && phase_g < 1.0f))
        throw std::invalid_argument("phase_g must be in (-1, 1)");
    voxel_from_world_ = world_from_voxel.inverse_affine();
    // A world plane n . x <= d holds at x = A v + b where (A^T n) . v <= d - n . b.
    const auto &m = world_from_voxel.m;
    for (const ClipPlane &c : clip) {
        if (!(std::isfinite(c.n.x) && std::isfinite(c.n.y) && std::isfinite(c.n.z) && std::isfinite(c.d)))
            throw std::invalid_argument("a clip plane has non-finite values");
        if (!(length(c.n) > 0.0f)) throw std::invalid_argument("a clip plane has a zero normal");
        Vec3f n(float(m[0] * c.n.x + m[4] * c.n.y + m[8] * c.n.z), float(m[1] * c.n.x + m[5] * c.n.y + m[9] * c.n.z),
                float(m[2] * c.n.x + m[6] * c.n.y + m[10] * c.n.z));
        float d = float(double(c.d) - (double(c.n.x) * m[3] + double(c.n.y) * m[7] + double(c.n.z) * m[11]));
        float scale = 1.0f / length(n);  // unit normals in voxel space keep the interval arithmetic tame
        clip_.push_back({n * scale, d * scale});
    }
    if (grid_.type() == VoxelType::Float32) {
        // The majorant and the table assume finite HU; NaN would slip past both.
        for (int k = 0; k < grid_.nz(); ++k)
            for (int j = 0; j < grid_.ny(); ++j)
                for (int i = 0; i < grid_.nx(); ++i)
                    if (!std::isfinite(grid_.at(i, j, k)))
                        throw std::invalid_argument("voxels contain NaN or infinite values");
    }
    if (!albedo_.empty()) {
        if (albedo_.nx != grid_.nx() || albedo_.ny != grid_.ny() || albedo_.nz != grid_.nz())
            throw std::invalid_argument("the albedo grid's dimensions " + std::to_string(albedo_.nx) + " x " +
                                        std::to_string(albedo_.ny) + " x " + std::to_string(albedo_.nz) +
                                        " (nx, ny, nz) differ from the voxels' " + std::to_string(grid_.nx()) + " x " +
                                        std::to_string(grid_.ny()) + " x " + std::to_string(grid_.nz()));
        const size_t n = size_t(albedo_.nx) * albedo_.ny * albedo_.nz * 3;
        for (size_t i = 0; i < n; ++i)
            if (!(albedo_.data[i] >= 0.0f && albedo_.data[i] <= 1.0f))
                throw std::invalid_argument("the albedo grid has values that are not finite numbers in [0, 1]");
    }
    majorant_ = std::make_shared<const MajorantGrid>(grid_, tf_, majorant_block);

    Bounds3f vb = grid_.voxel_bounds();
    sample_bounds_ = vb;
    sample_bounds_.lo = vb.lo - Vec3f(1e-3f);
    sample_bounds_.hi = vb.hi + Vec3f(1e-3f);
    for (int c = 0; c < 8; ++c) {
        Vec3f corner((c & 1) ? vb.hi.x : vb.lo.x, (c & 2) ? vb.hi.y : vb.lo.y, (c & 4) ? vb.hi.z : vb.lo.z);
        world_bounds_.expand(world_from_voxel_.apply_point(corner));
    }
    min_voxel_size_ = std::min({length(world_from_voxel_.apply_vector({1, 0, 0})),
                                length(world_from_voxel_.apply_vector({0, 1, 0})),
                                length(world_from_voxel_.apply_vector({0, 0, 1}))});
    const Vec3f a = world_from_voxel_.apply_vector({1, 0, 0}), b = world_from_voxel_.apply_vector({0, 1, 0}),
                c = world_from_voxel_.apply_vector({0, 0, 1});
    voxel_volume_edge_ = std::cbrt(std::fabs(dot(a, cross(b, c))));
}

std::shared_ptr<const GridMedium> GridMedium::with_transfer_function(TransferFunction tf) const {
    ContentHasher before, after;
    tf_.hash_extinction(before);
    tf.hash_extinction(after);
    auto out = std::make_shared<GridMedium>(*this);
    out->tf_ = std::move(tf);
    if (before.digest() != after.digest())
        out->majorant_ = std::make_shared<const MajorantGrid>(grid_, out->tf_, majorant_->block_size());
    return out;
}

float GridMedium::sigma_t_floor(const Bounds3f &world_box, const MajorantGrid *floors) const {
    const MajorantGrid &blocks = floors ? *floors : *majorant_;
    Bounds3f vb;
    for (int c = 0; c < 8; ++c) {
        Vec3f corner((c & 1) ? world_box.hi.x : world_box.lo.x, (c & 2) ? world_box.hi.y : world_box.lo.y,
                     (c & 4) ? world_box.hi.z : world_box.lo.z);
        Vec3f v = voxel_from_world_.apply_point(corner);
        if (!inside_clip(v)) return 0.0f;  // the clip region is convex: the box is inside iff its corners are
        vb.expand(v);
    }
    const Bounds3f grid_box = grid_.voxel_bounds();
    for (int a = 0; a < 3; ++a)
        if (vb.lo[a] < grid_box.lo[a] || vb.hi[a] > grid_box.hi[a]) return 0.0f;
    // Block index of a voxel coordinate: floor((p + 0.5) / B), as the DDA counts them.
    const float inv_b = 1.0f / float(blocks.block_size());
    const int dims[3] = {blocks.bx(), blocks.by(), blocks.bz()};
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::clamp(int(std::floor((vb.lo[a] + 0.5f) * inv_b)), 0, dims[a] - 1);
        // A box that ends on a block boundary does not reach into the next block.
        hi[a] = std::clamp(int(std::ceil((vb.hi[a] + 0.5f) * inv_b)) - 1, lo[a], dims[a] - 1);
    }
    float floor = kInfinity;
    for (int k = lo[2]; k <= hi[2]; ++k)
        for (int j = lo[1]; j <= hi[1]; ++j)
            for (int i = lo[0]; i <= hi[0]; ++i) floor = std::min(floor, blocks.floor_at(i, j, k));
    return floor;
}

}  // namespace lvox
