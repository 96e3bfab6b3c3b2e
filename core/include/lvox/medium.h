// A heterogeneous medium from a CT volume: HU voxels placed in the world by world_from_voxel,
// classified by a transfer function, with a majorant grid for empty-space skipping. An optional
// per-voxel RGB albedo grid (a pre-classified or colour volume) replaces the transfer function's
// albedo; sigma_t always comes from the transfer function applied to the interpolated scalar.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

#include "lvox/majorant_grid.h"
#include "lvox/transfer_function.h"
#include "lvox/voxel_grid.h"

namespace lvox {

// Half-width, in voxels, of the central differences of the normal guide.
constexpr float kGuideGradientStep = 2.0f;

// A half-space that clipping keeps, n . x <= d (world units where given, voxel units inside).
struct ClipPlane {
    Vec3f n;
    float d;
};

// A 64-bit digest (of a grid's bytes), computed on first use and kept: hashing a scan's voxels is a
// pass over every byte, paid once per medium however many renders ask. Thread-safe. Copies share it (a
// copy of a medium references the same bytes); the declared copies leave no implicit moves, so a move
// copies too and none is ever left without a state.
class LazyDigest {
  public:
    LazyDigest() = default;
    LazyDigest(const LazyDigest &) = default;
    LazyDigest &operator=(const LazyDigest &) = default;
    template <typename F>
    uint64_t get(F &&compute) const {
        std::call_once(state_->once, [&] { state_->value = compute(); });
        return state_->value;
    }

  private:
    struct State {
        std::once_flag once;
        uint64_t value = 0;
    };
    std::shared_ptr<State> state_ = std::make_shared<State>();
};

// Per-voxel RGB single-scattering albedo beside a medium's scalar grid: float32, (nz, ny, nx, 3) with
// x fastest and the channels innermost, the same dimensions and voxel-centre convention as the VoxelGrid.
struct AlbedoGrid {
    const float *data = nullptr;  // null: no grid (the transfer function's albedo is used)
    int nx = 0, ny = 0, nz = 0;
    std::shared_ptr<const void> owner;  // keeps `data` alive (no copy of large grids)

    // Owns a copy of the values (nz * ny * nx * 3 of them; convenient for tests).
    static AlbedoGrid from_floats(std::vector<float> values, int nx, int ny, int nz);
    bool empty() const { return data == nullptr; }
    size_t bytes() const { return data ? size_t(nx) * ny * nz * 3 * sizeof(float) : 0; }
    RGB at(int i, int j, int k) const {
        const float *v = data + 3 * ((size_t(k) * ny + j) * nx + i);
        return {v[0], v[1], v[2]};
    }
    // Trilinear interpolation per channel at voxel coordinates p, clamped to the outermost voxel
    // centres (as VoxelGrid::lookup).
    RGB lookup(const Vec3f &p) const;
};

class GridMedium {
  public:
    // Throws std::invalid_argument when world_from_voxel is not an invertible affine map, or when a
    // clip plane is not finite or has no normal. `clip` (world space) keeps where every plane holds:
    // the medium is empty elsewhere, for every integrator and for the point cloud alike. `albedo`,
    // when not empty, must have the grid's dimensions and finite values in [0, 1] (else
    // std::invalid_argument); it then gives the albedo in place of the transfer function's.
    GridMedium(VoxelGrid grid, TransferFunction tf, const Transform &world_from_voxel, float phase_g = 0.0f,
               int majorant_block = 8, const std::vector<ClipPlane> &clip = {}, AlbedoGrid albedo = {});

    const VoxelGrid &grid() const { return grid_; }
    const TransferFunction &transfer_function() const { return tf_; }
    // The per-voxel albedo (empty when the transfer function gives it).
    const AlbedoGrid &albedo_grid() const { return albedo_; }
    const MajorantGrid &majorant() const { return *majorant_; }
    // The same medium classified by another transfer function (an edit of it in the app). The voxels
    // and their digest are shared; so is the majorant grid, a pass over every voxel, when the new
    // function's extinction is the old one's (a colour-only edit), else it is built anew.
    std::shared_ptr<const GridMedium> with_transfer_function(TransferFunction tf) const;
    const Transform &world_from_voxel() const { return world_from_voxel_; }
    const Transform &voxel_from_world() const { return voxel_from_world_; }
    float phase_g() const { return g_; }
    Bounds3f world_bounds() const { return world_bounds_; }
    // Shortest world-space length of one voxel edge (sets the ray-marching step).
    float min_voxel_size() const { return min_voxel_size_; }
    // The edge of a cube of one voxel's volume (the voxel edge where voxels are cubes).
    float voxel_volume_edge() const { return voxel_volume_edge_; }

    Ray to_voxel(const Ray &world_ray) const {
        return {voxel_from_world_.apply_point(world_ray.o), voxel_from_world_.apply_vector(world_ray.d)};
    }
    // sigma_t and albedo at a point given in voxel coordinates (zero outside the grid). The box is
    // widened by a hair so that samples placed exactly on its faces by the marchers count as inside.
    // With an albedo grid the albedo is its interpolated value, not the transfer function's.
    MediumSample sample_voxel(const Vec3f &p) const {
        if (!sample_bounds_.contains(p) || !inside_clip(p)) return {};
        TFSample s = tf_.evaluate(grid_.lookup(p));
        return {tf_.extinction_color() * s.sigma_t, albedo_.empty() ? s.albedo : albedo_.lookup(p)};
    }
    // World-space direction of the gradient of the channel-averaged sigma_t at a point given in voxel
    // coordinates (unscaled central differences kGuideGradientStep voxels either side: wider than one
    // voxel, so that a CT's voxel noise does not speckle the normal guide). Gradients transform with
    // the transpose of voxel_from_world.
    Vec3f sigma_t_gradient_world(const Vec3f &p) const {
        auto f = [&](const Vec3f &q) { return average(sample_voxel(q).sigma_t); };
        constexpr float h = kGuideGradientStep;
        Vec3f g_voxel(f(p + Vec3f(h, 0, 0)) - f(p - Vec3f(h, 0, 0)),
                      f(p + Vec3f(0, h, 0)) - f(p - Vec3f(0, h, 0)),
                      f(p + Vec3f(0, 0, h)) - f(p - Vec3f(0, 0, h)));
        const auto &m = voxel_from_world_.m;
        return {float(m[0] * g_voxel.x + m[4] * g_voxel.y + m[8] * g_voxel.z),
                float(m[1] * g_voxel.x + m[5] * g_voxel.y + m[9] * g_voxel.z),
                float(m[2] * g_voxel.x + m[6] * g_voxel.y + m[10] * g_voxel.z)};
    }
    // A lower bound of sigma_t (every channel) over a world box: the least floor of the blocks of
    // `floors` (a MajorantGrid of this medium's grid and transfer function; the medium's own majorant
    // where null) that the box overlaps, and 0 where any of it lies outside the grid or the clip region.
    float sigma_t_floor(const Bounds3f &world_box, const MajorantGrid *floors = nullptr) const;
    // Whether a voxel-space point is on the kept side of every clip plane.
    bool inside_clip(const Vec3f &p) const {
        for (const ClipPlane &c : clip_)
            if (!(dot(c.n, p) <= c.d)) return false;
        return true;
    }
    // Narrows [t0, t1] of a voxel-space ray to where it is inside the clip region (a convex set, so
    // one interval); false when nothing is left.
    bool clip_interval(const Ray &voxel_ray, float &t0, float &t1) const {
        for (const ClipPlane &c : clip_) {
            float a = dot(c.n, voxel_ray.d), b = c.d - dot(c.n, voxel_ray.o);
            if (std::fabs(a) < 1e-12f) {
                if (b < 0.0f) return false;
            } else if (a > 0.0f) {
                t1 = std::min(t1, b / a);
            } else {
                t0 = std::max(t0, b / a);
            }
        }
        return t0 < t1;
    }
    bool clipped() const { return !clip_.empty(); }
    size_t bytes() const { return grid_.bytes() + majorant_->bytes() + tf_.bytes() + albedo_.bytes(); }
    // `with_albedo` false: all but the albedo (Scene::extinction_hash), which is the albedo grid's
    // values where there is one (the transfer function's albedo is unused then), else the table's.
    void hash(ContentHasher &h, bool with_albedo = true) const {
        h.value(voxels_digest_.get([&] {
            ContentHasher v;
            grid_.hash(v);
            return v.digest();
        }));
        tf_.hash_extinction(h);
        if (with_albedo) {
            h.value(!albedo_.empty());
            if (albedo_.empty()) tf_.hash_albedo(h);
            else h.value(albedo_digest_.get([&] {
                ContentHasher a;
                a.bytes(albedo_.data, albedo_.bytes());
                return a.digest();
            }));
        }
        h.value(world_from_voxel_.m);
        h.value(g_);
        h.value(majorant_->block_size());
        for (const ClipPlane &c : clip_) {
            h.value(c.n.x), h.value(c.n.y), h.value(c.n.z), h.value(c.d);
        }
    }

  private:
    VoxelGrid grid_;
    TransferFunction tf_;
    Transform world_from_voxel_, voxel_from_world_;
    float g_ = 0.0f;
    std::shared_ptr<const MajorantGrid> majorant_;  // shared by the copies that with_transfer_function makes
    Bounds3f world_bounds_;
    Bounds3f sample_bounds_;
    float min_voxel_size_ = 1.0f;
    float voxel_volume_edge_ = 1.0f;
    std::vector<ClipPlane> clip_;  // voxel space
    AlbedoGrid albedo_;
    LazyDigest voxels_digest_, albedo_digest_;  // of the grid's and the albedo grid's bytes
};

// Henyey-Greenstein phase function; g = 0 is isotropic. cos_theta is between the propagation
// directions of incident and scattered light.
inline float phase_hg(float cos_theta, float g) {
    if (std::fabs(g) < 1e-4f) return kInv4Pi;
    float denom = 1.0f + g * g - 2.0f * g * cos_theta;
    return kInv4Pi * (1.0f - g * g) / (denom * std::sqrt(std::max(denom, 1e-12f)));
}

}  // namespace lvox
