#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "lvox/parallel.h"
#include "lvox/pointcloud/direct_cache.h"
#include "lvox/pointcloud/lvoxel.h"

namespace lvox {

namespace {

constexpr uint64_t kLvoxelSalt = 0x2f8e61c4b03a7d95ull;

// Whether the medium's majorant blocks over a voxel-space box are all empty: then so is every voxel
// whose trilinear footprint reaches into it (a block's bound covers a voxel of border), and the
// box's voxels need not be read (most of a CT's top cells are air).
bool majorant_empty(const GridMedium &m, const Bounds3f &vb) {
    const MajorantGrid &g = m.majorant();
    const float inv_b = 1.0f / float(g.block_size());
    auto block = [&](float v, int n) { return std::clamp(int(std::floor((v + 0.5f) * inv_b)), 0, n - 1); };
    const int i0 = block(vb.lo.x, g.bx()), i1 = block(vb.hi.x, g.bx());
    const int j0 = block(vb.lo.y, g.by()), j1 = block(vb.hi.y, g.by());
    const int k0 = block(vb.lo.z, g.bz()), k1 = block(vb.hi.z, g.bz());
    for (int k = k0; k <= k1; ++k)
        for (int j = j0; j <= j1; ++j)
            for (int i = i0; i <= i1; ++i)
                if (g.at(i, j, k) > 0.0f) return false;
    return true;
}

// The voxel-space box of a world box in medium m (its corners' bounds).
Bounds3f voxel_box(const GridMedium &m, const Bounds3f &box) {
    Bounds3f vb;
    for (int c = 0; c < 8; ++c) {
        Vec3f corner((c & 1) ? box.hi.x : box.lo.x, (c & 2) ? box.hi.y : box.lo.y, (c & 4) ? box.hi.z : box.lo.z);
        vb.expand(m.voxel_from_world().apply_point(corner));
    }
    return vb;
}

// Whether a voxel-space box misses grid g's voxels (and the trilinear footprints of them) altogether.
bool outside_grid(const VoxelGrid &g, const Bounds3f &vb) {
    return std::ceil(vb.hi.x) < 0 || std::ceil(vb.hi.y) < 0 || std::ceil(vb.hi.z) < 0 ||
           std::floor(vb.lo.x) > g.nx() - 1 || std::floor(vb.lo.y) > g.ny() - 1 || std::floor(vb.lo.z) > g.nz() - 1;
}

// Whether every active medium's majorant blocks over a world box are empty (or it lies outside them).
bool majorant_empty_box(const Scene &scene, const Bounds3f &box) {
    for (const GridMedium *m : scene.active_media()) {
        const Bounds3f vb = voxel_box(*m, box);
        if (!outside_grid(m->grid(), vb) && !majorant_empty(*m, vb)) return false;
    }
    return true;
}

// Upper bound of sigma_t (all channels, all media) over a world box: the voxels whose trilinear
// footprint reaches into it, classified through the transfer function's range maximum.
float sigma_bound(const Scene &scene, const Bounds3f &box) {
    float bound = 0.0f;
    for (const GridMedium *m : scene.active_media()) {
        const Bounds3f vb = voxel_box(*m, box);
        const VoxelGrid &g = m->grid();
        int i0 = int(std::floor(vb.lo.x)), i1 = int(std::ceil(vb.hi.x));
        int j0 = int(std::floor(vb.lo.y)), j1 = int(std::ceil(vb.hi.y));
        int k0 = int(std::floor(vb.lo.z)), k1 = int(std::ceil(vb.hi.z));
        if (outside_grid(g, vb) || majorant_empty(*m, vb)) continue;
        float vmin, vmax;
        g.range(i0, i1, j0, j1, k0, k1, vmin, vmax);
        if (!(vmax >= vmin)) continue;
        bound += m->transfer_function().max_sigma_t(vmin, vmax) * max_component(m->transfer_function().extinction_color());
    }
    return bound;
}

// Blocks of this many voxels bound sigma_t from below for the burial test: the renderer's majorant
// blocks (8 voxels, with a voxel of border) are too coarse for it, any air within 20 voxels spoiling them.
constexpr int kFloorBlock = 2;

// A lower bound of sigma_t (all media) over a world box; floors[i] belongs to active medium i.
float sigma_floor(const Scene &scene, const std::vector<MajorantGrid> &floors, const Bounds3f &box) {
    float floor = 0.0f;
    for (size_t i = 0; i < floors.size(); ++i) floor += scene.active_media()[i]->sigma_t_floor(box, &floors[i]);
    return floor;
}

// A box is buried when the medium around it, out to some margin, is so dense that every path from
// outside to it crosses at least this optical depth: the light that reaches it is under e^-4 (1.8 %) of
// what falls on the body and what it sends back out under e^-8 of that, so neither its size nor its
// variation shows, and one lvoxel models it. (The skin preset filled a head with 1-voxel lvoxels:
// 710 k for 689 k occupied voxels, most of them out of sight and out of the light.)
constexpr float kBuriedOpticalDepth = 4.0f;

MediumSample sample_point(const Scene &scene, const Vec3f &p) {
    MediumSample sum;
    RGB sigma_s(0.0f);
    for (const GridMedium *m : scene.active_media()) {
        MediumSample s = m->sample_voxel(m->voxel_from_world().apply_point(p));
        sum.sigma_t += s.sigma_t;
        sigma_s += s.albedo * s.sigma_t;
    }
    sum.albedo = sigma_s;  // here: sigma_s itself, not the albedo
    return sum;
}

// The means of sigma_t and sigma_s over a box from `n` sub-samples (stratified over the eight
// octants, jittered within each), the draws fixed by the box's key; and the range of max(sigma_t).
// Recolouring an lvoxel repeats exactly these draws.
struct BoxMeans {
    RGB sigma_t{0.0f}, sigma_s{0.0f};
    float s_min = kInfinity, s_max = 0.0f;
    float octant_sigma[8] = {0, 0, 0, 0, 0, 0, 0, 0};  // mean-channel sigma_t of each octant's draws, averaged
};
BoxMeans box_means(const Scene &scene, const Bounds3f &box, uint64_t key, int n) {
    PCG32 rng(mix64(key), mix64(key ^ kLvoxelSalt));
    const Vec3f e = box.extent();
    BoxMeans m;
    RGB sum_t(0.0f), sum_s(0.0f);
    for (int k = 0; k < n; ++k) {
        int o = k % 8;
        Vec3f u(0.5f * (float(o & 1) + rng.next_float()), 0.5f * (float((o >> 1) & 1) + rng.next_float()),
                0.5f * (float((o >> 2) & 1) + rng.next_float()));
        if (n < 8) u = Vec3f(rng.next_float(), rng.next_float(), rng.next_float());
        MediumSample ms = sample_point(scene, box.lo + e * u);
        if (n >= 8) m.octant_sigma[o] += (ms.sigma_t.x + ms.sigma_t.y + ms.sigma_t.z) * (1.0f / 3.0f);
        sum_t += ms.sigma_t;
        sum_s += ms.albedo;
        float s = max_component(ms.sigma_t);
        m.s_min = std::min(m.s_min, s);
        m.s_max = std::max(m.s_max, s);
    }
    m.sigma_t = sum_t * (1.0f / float(n));
    m.sigma_s = sum_s * (1.0f / float(n));
    if (n >= 8)
        for (int o = 0; o < 8; ++o) m.octant_sigma[o] /= float(n / 8 + (o < n % 8 ? 1 : 0));
    return m;
}

Bounds3f child_box(const Bounds3f &box, int o) {
    Vec3f c = box.centroid();
    Bounds3f child;
    child.lo = Vec3f((o & 1) ? c.x : box.lo.x, (o & 2) ? c.y : box.lo.y, (o & 4) ? c.z : box.lo.z);
    child.hi = Vec3f((o & 1) ? box.hi.x : c.x, (o & 2) ? box.hi.y : c.y, (o & 4) ? box.hi.z : c.z);
    return child;
}
uint64_t child_key(uint64_t key, int o) { return mix64(key * 8 + uint64_t(o) + 1); }

// The world bounds of the active media.
Bounds3f media_domain(const Scene &scene) {
    Bounds3f domain;
    for (const GridMedium *m : scene.active_media()) domain.expand(m->world_bounds());
    return domain;
}

uint64_t top_cell_key(uint64_t seed, size_t c) { return mix64(seed ^ kLvoxelSalt ^ mix64(c)); }

// The octant of a box that holds p (the upper one on a plane between two).
int octant_of(const Bounds3f &box, const Vec3f &p) {
    const Vec3f c = box.centroid();
    return (p.x >= c.x ? 1 : 0) | (p.y >= c.y ? 2 : 0) | (p.z >= c.z ? 4 : 0);
}

// An optically thick box (over max_optical_size: what the renderer does not read the caches of, but
// gathers see) has its direct light cached as the extinction-weighted mean of its eight octants'
// centres' light, not its centre's: across it the light falls off too much (a box straddling the
// skin has a self-shadowed centre, or one in the air beside it).
struct OctantWeights {
    float w[8];
};

// LvoxelOrigin::path: the depth in its low 4 bits, then 3 bits of octant per level.
constexpr int kMaxOriginDepth = 9;

struct Sampler {
    const Scene &scene;
    const LvoxelSettings &st;
    const std::vector<MajorantGrid> &floors;  // per active medium, fine blocks bounding sigma_t from below
    const LvoxelCells &top;
    float min_edge;  // world units: lvoxel_min_size's edge (the footprint's may be larger over a box)
    float voxel;     // world units: the margins tried for burial are 1 to 4 of these
    std::atomic<size_t> &kept;  // lvoxels kept by all threads so far
    size_t limit;               // most lvoxels the memory budget allows
    size_t cells = 0;
    size_t buried = 0;  // lvoxels kept whole because they are buried

    std::vector<LvoxelOrigin> *origins = nullptr;  // where each kept lvoxel came from (null: not recorded)
    std::vector<std::pair<uint32_t, OctantWeights>> *thick_out = nullptr;  // kept thick lvoxels' octant weights
    bool origins_overflow = false;       // an lvoxel deeper than LvoxelOrigin::path can say

    uint32_t child_path(uint32_t path, int o) {
        const uint32_t depth = path & 15u;
        if (depth >= kMaxOriginDepth) {
            origins_overflow = true;
            return path;
        }
        return (path & ~15u) | (uint32_t(o) << (4 + 3 * depth)) | (depth + 1);
    }

    // A top-level cell, or an octant the footprint rule split it into: split on while the rule says so,
    // then sample as one group cell. Where the group cell is optically thin as a whole (what an lvoxel of
    // its size would need to be cached), its lvoxels (contiguous: depth first) share one gather.
    // `edge` is the cell's nominal edge (the top cells', halved per level: exactly what group_edge_at says).
    void visit_cell(const Bounds3f &box, float edge, uint64_t key, uint32_t cell, uint32_t path,
                    std::vector<Lvoxel> &out, std::vector<uint32_t> &group) {
        if (kept.load(std::memory_order_relaxed) > limit) return;  // over budget: the caller throws
        if (top.must_split(box)) {
            if (majorant_empty_box(scene, box)) return;
            ++cells;
            for (int o = 0; o < 8; ++o)
                visit_cell(child_box(box, o), 0.5f * edge, child_key(key, o), cell, child_path(path, o), out, group);
            return;
        }
        const size_t first = out.size();
        visit(box, key, cell, path, out);
        uint32_t shared = UINT32_MAX;
        float best = kInfinity, sigma_max = 0.0f;
        for (size_t q = first; q < out.size(); ++q) {
            float d2 = dot(out[q].center - box.centroid(), out[q].center - box.centroid());
            sigma_max = std::max(sigma_max, max_component(out[q].sigma_t));
            if (d2 < best) best = d2, shared = uint32_t(q);
        }
        const bool thin_cell = sigma_max * edge <= st.max_optical_size;
        for (size_t q = first; q < out.size(); ++q) group.push_back(thin_cell ? shared : uint32_t(q));
    }

    // Depth-first: averages sub-samples over the box, splits it into octants while the optical
    // depth across it may vary too much, and appends the lvoxels it keeps to `out`.
    void visit(const Bounds3f &box, uint64_t key, uint32_t cell, uint32_t path, std::vector<Lvoxel> &out) {
        if (kept.load(std::memory_order_relaxed) > limit) return;  // over budget: the caller throws
        ++cells;
        Vec3f e = box.extent();
        float edge = std::max(e.x, std::max(e.y, e.z));
        const bool can_split = st.adaptive && edge > 1.5f * std::max(min_edge, st.footprint.edge(box));
        // A box that cannot split needs no bound of its variation: only whether it may hold medium,
        // which the majorant blocks say at once (the sub-samples then find whether it does).
        float bound = 0.0f;
        if (can_split) {
            bound = sigma_bound(scene, box);
            if (!(bound > 0.0f)) return;  // the transfer function makes all of it empty
        } else if (majorant_empty_box(scene, box)) {
            return;
        }
        const BoxMeans means = box_means(scene, box, key, st.samples);
        bool varies = edge * (std::max(bound, means.s_max) - means.s_min) > st.split_threshold;
        bool thick = edge * max_component(means.sigma_t) > st.max_optical_size;
        bool split = can_split && (varies || thick);
        if (split) {
            // Wider margins bury boxes in fainter media; narrower ones reach closer to a boundary.
            for (int m = 1; m <= 4 && split; ++m) {
                const float margin = float(m) * voxel;
                const Bounds3f around{box.lo - Vec3f(margin), box.hi + Vec3f(margin)};
                if (sigma_floor(scene, floors, around) * margin >= kBuriedOpticalDepth) split = false;
            }
            if (!split) ++buried;
        }
        if (split) {
            for (int o = 0; o < 8; ++o) visit(child_box(box, o), child_key(key, o), cell, child_path(path, o), out);
            return;
        }
        if (!(max_component(means.sigma_t) > 0.0f)) return;
        Lvoxel lv;
        lv.center = box.centroid();
        lv.half = 0.5f * edge;
        lv.sigma_t = means.sigma_t;
        lv.sigma_s = means.sigma_s;
        if (edge * max_component(means.sigma_t) > st.max_optical_size && st.samples >= 8) {
            OctantWeights w;
            for (int o = 0; o < 8; ++o) w.w[o] = means.octant_sigma[o];
            thick_out->push_back({uint32_t(out.size()), w});
        }
        out.push_back(lv);
        if (origins) origins->push_back({cell, path});
        kept.fetch_add(1, std::memory_order_relaxed);
    }
};

}  // namespace

float lvoxel_unit(const Scene &scene) {
    // By volume: a scan of 0.68 x 0.68 x 1 mm voxels made 1.6 lvoxels per occupied voxel at its 0.68 mm edge.
    float voxel = kInfinity;
    for (const GridMedium *m : scene.active_media()) voxel = std::min(voxel, m->voxel_volume_edge());
    return std::isfinite(voxel) ? voxel : scene.min_voxel_size();
}

float lvoxel_cell_edge(const Scene &scene, const LvoxelSettings &st) {
    return std::max(st.size * lvoxel_unit(scene), st.footprint.top_edge);
}

namespace {
// The span [d_min, d_max] of the distances from p to the points of a box.
void distance_span(const Bounds3f &box, const Vec3f &p, float &d_min, float &d_max) {
    float near2 = 0.0f, far2 = 0.0f;
    for (int a = 0; a < 3; ++a) {
        const float below = box.lo[a] - p[a], above = p[a] - box.hi[a];
        const float out = std::max(0.0f, std::max(below, above));
        const float far = std::max(std::fabs(p[a] - box.lo[a]), std::fabs(p[a] - box.hi[a]));
        near2 += out * out;
        far2 += far * far;
    }
    d_min = std::sqrt(near2);
    d_max = std::sqrt(far2);
}

float half_octave_below(float x) { return std::exp2(0.5f * std::floor(2.0f * std::log2(x))); }
}  // namespace

float LvoxelFootprint::edge(const Bounds3f &box) const {
    if (!(slope > 0.0f)) return 0.0f;
    float d_min, d_max;
    distance_span(box, pivot, d_min, d_max);
    return slope * std::max(0.0f, std::max(radius - d_max, d_min - radius));
}

LvoxelFootprint lvoxel_footprint(const Scene &scene, int film_height, float pixels) {
    LvoxelFootprint fp;
    if (!(pixels > 0.0f) || film_height < 1 || !scene.has_media()) return fp;
    const PinholeCamera &camera = scene.camera();
    const float R = length(camera.position() - camera.look_at());
    const float slope = pixels * 2.0f * camera.tan_half_fov() / float(film_height);
    if (!(R > 0.0f) || !std::isfinite(R) || !(slope > 0.0f) || !std::isfinite(slope)) return fp;
    fp.pivot = camera.look_at();
    fp.radius = std::exp2(std::floor(8.0f * std::log2(R)) / 8.0f);
    fp.slope = slope;
    // The coarsest and finest edges allowed over the majorant blocks that may hold medium (each block's
    // voxels to the grid's last: a partial block ends there), each block bounded by its corners' box.
    float coarsest = 0.0f, finest = kInfinity;
    for (const GridMedium *m : scene.active_media()) {
        const MajorantGrid &g = m->majorant();
        const VoxelGrid &grid = m->grid();
        const float B = float(g.block_size());
        for (int k = 0; k < g.bz(); ++k)
            for (int j = 0; j < g.by(); ++j)
                for (int i = 0; i < g.bx(); ++i) {
                    if (!(g.at(i, j, k) > 0.0f)) continue;
                    const Vec3f lo(float(i) * B - 0.5f, float(j) * B - 0.5f, float(k) * B - 0.5f);
                    const Vec3f hi(std::min(lo.x + B, float(grid.nx()) - 0.5f), std::min(lo.y + B, float(grid.ny()) - 0.5f),
                                   std::min(lo.z + B, float(grid.nz()) - 0.5f));
                    Bounds3f block;
                    for (int c = 0; c < 8; ++c)
                        block.expand(m->world_from_voxel().apply_point(
                            Vec3f((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z)));
                    const float e = fp.edge(block);
                    coarsest = std::max(coarsest, e);
                    finest = std::min(finest, e);
                }
    }
    if (!(coarsest > 0.0f) || !std::isfinite(coarsest)) coarsest = 0.0f;
    fp.top_edge = coarsest > 0.0f ? half_octave_below(coarsest) : 0.0f;
    fp.min_edge = std::isfinite(finest) ? finest : 0.0f;
    return fp;
}

// A cell splits on for the footprint once more than this factor coarser than what it allows: the group
// cells' edges then lie within about [2^-3/4, 2^1/4] of it (the cells halve; "about": the allowed edge grows
// a little as a cell shrinks), about the half-octave rounding's mean.
constexpr float kFootprintSlack = 1.18920712f;  // 2^(1/4)

LvoxelCells::LvoxelCells(const Scene &scene, const LvoxelSettings &st)
    : domain_(media_domain(scene)), edge_(lvoxel_cell_edge(scene, st)), size_edge_(st.size * lvoxel_unit(scene)),
      footprint_(st.footprint) {
    if (!scene.has_media() || domain_.empty() || !(edge_ > 0.0f) || !std::isfinite(edge_)) {
        *this = LvoxelCells();  // no cells: nothing to sample
        return;
    }
    const Vec3f ext = domain_.extent();
    nx_ = std::max(1, int(std::ceil(ext.x / edge_)));
    ny_ = std::max(1, int(std::ceil(ext.y / edge_)));
    nz_ = std::max(1, int(std::ceil(ext.z / edge_)));
}

Bounds3f LvoxelCells::box(size_t c) const {
    const int i = int(c % nx_), j = int((c / nx_) % ny_), k = int(c / (size_t(nx_) * ny_));
    Bounds3f b;
    b.lo = domain_.lo + Vec3f(float(i), float(j), float(k)) * edge_;
    b.hi = b.lo + Vec3f(edge_);
    return b;
}

bool LvoxelCells::must_split(const Bounds3f &box) const {
    const Vec3f e = box.extent();
    const float edge = std::max(e.x, std::max(e.y, e.z));
    return edge > kFootprintSlack * std::max(size_edge_, footprint_.edge(box));
}

float LvoxelCells::group_edge_at(const Vec3f &p) const {
    if (!(edge_ > 0.0f) || nx_ < 1) return 0.0f;
    auto index = [&](float v, float lo, int n) { return std::clamp(int(std::floor((v - lo) / edge_)), 0, n - 1); };
    const size_t c = size_t(index(p.x, domain_.lo.x, nx_)) +
                     size_t(nx_) * (size_t(index(p.y, domain_.lo.y, ny_)) + size_t(ny_) * size_t(index(p.z, domain_.lo.z, nz_)));
    Bounds3f b = box(c);
    float edge = edge_;
    while (must_split(b)) {
        b = child_box(b, octant_of(b, p));
        edge *= 0.5f;
    }
    return edge;
}

std::vector<Lvoxel> sample_lvoxels(const Scene &scene, const LvoxelSettings &st, const DirectSettings &direct_settings,
                                   const PreprocessContext &ctx, LvoxelStats *stats,
                                   std::vector<uint32_t> *indirect_group, std::vector<LvoxelOrigin> *origins) {
    std::vector<Lvoxel> lvoxels;
    if (origins) origins->clear();
    if (!scene.has_media()) return lvoxels;
    const LvoxelCells top(scene, st);
    const float voxel = lvoxel_unit(scene);
    const float top_edge = top.edge();
    const size_t top_cells = top.count();
    if (top_cells > (size_t(1) << 31)) throw std::invalid_argument("lvoxel_size is too small for the volume's extent");

    // The burial test's fine floor blocks, only where a top cell may split (the footprint rule can
    // leave none that may; then a pass over every voxel would be wasted).
    const float min_edge = st.min_size * voxel;
    // A box's footprint edge is at least the finest block's less the slope times the box's diagonal (the distance
    // is 1-Lipschitz, and a box that may hold medium meets a block): no box under that edge can split.
    const float finest_footprint = st.footprint.min_edge - st.footprint.slope * 1.7320508f * top_edge;
    const bool may_split = st.adaptive && top_edge > 1.5f * std::max(min_edge, finest_footprint);
    std::vector<MajorantGrid> floors;
    for (const GridMedium *m : may_split ? scene.active_media() : std::vector<const GridMedium *>{}) {
        const size_t voxels = size_t(m->grid().nx()) * m->grid().ny() * m->grid().nz();
        ctx.check_budget(voxels / (kFloorBlock * kFloorBlock * kFloorBlock), 2 * sizeof(float),
                         "blocks bounding sigma_t for the lvoxels", "raise lvoxel_size");
        const bool nested = m->majorant().block_size() % kFloorBlock == 0;  // skip its empty blocks
        floors.emplace_back(m->grid(), m->transfer_function(), kFloorBlock, nested ? &m->majorant() : nullptr);
    }

    // Top-level cells in parallel; each chunk keeps its own list, joined in chunk order.
    const size_t chunk = 64;
    ctx.check_budget((top_cells + chunk - 1) / chunk, sizeof(std::vector<Lvoxel>) + sizeof(size_t),
                     "blocks of top-level lvoxel cells", "raise lvoxel_size");
    // The count is known only while sampling: every thread stops once the kept lvoxels pass the budget.
    const size_t limit = ctx.memory_budget ? ctx.memory_budget / kLvoxelCloudBytes : SIZE_MAX - 1;
    std::atomic<size_t> kept{0};
    std::vector<std::vector<Lvoxel>> parts((top_cells + chunk - 1) / chunk);
    std::vector<std::vector<uint32_t>> groups(parts.size());  // per part, indices local to it
    std::vector<size_t> visited(parts.size(), 0), buried(parts.size(), 0);
    std::vector<std::vector<LvoxelOrigin>> part_origins(origins ? parts.size() : 0);
    std::vector<std::vector<std::pair<uint32_t, OctantWeights>>> part_thick(parts.size());
    std::atomic<bool> overflow{false};
    parallel_for(top_cells, ctx.threads, chunk, [&](size_t b, size_t e) {
        if (ctx.cancelled()) return;
        Sampler sampler{scene, st, floors, top, min_edge, voxel, kept, limit};
        sampler.origins = origins ? &part_origins[b / chunk] : nullptr;
        sampler.thick_out = &part_thick[b / chunk];
        std::vector<Lvoxel> &out = parts[b / chunk];
        std::vector<uint32_t> &group = groups[b / chunk];
        for (size_t c = b; c < e; ++c)
            sampler.visit_cell(top.box(c), top_edge, top_cell_key(ctx.seed, c), uint32_t(c), 0u, out, group);
        visited[b / chunk] = sampler.cells;
        buried[b / chunk] = sampler.buried;
        if (sampler.origins_overflow) overflow.store(true);
    });
    size_t total = 0;
    for (const auto &p : parts) total += p.size();
    ctx.check_budget(kept.load() > limit ? kept.load() : total, kLvoxelCloudBytes, "lvoxels or more",
                     "raise lvoxel_size and lvoxel_min_size");
    lvoxels.reserve(total);
    // The thick lvoxels' octant weights, by ascending index (each part's are ascending, and parts are joined in order).
    size_t thick_total = 0;
    for (const auto &t : part_thick) thick_total += t.size();
    ctx.check_budget(thick_total, sizeof(uint32_t) + sizeof(OctantWeights), "thick lvoxels' octant weights",
                     "raise lvoxel_max_optical_size");
    std::vector<uint32_t> thick_index;
    std::vector<OctantWeights> thick_weights;
    thick_index.reserve(thick_total);
    thick_weights.reserve(thick_total);
    if (indirect_group) {
        indirect_group->clear();
        indirect_group->reserve(total);
    }
    for (size_t p = 0; p < parts.size(); ++p) {
        const uint32_t offset = uint32_t(lvoxels.size());
        if (indirect_group)
            for (uint32_t g : groups[p]) indirect_group->push_back(offset + g);
        for (const auto &t : part_thick[p]) {
            thick_index.push_back(offset + t.first);
            thick_weights.push_back(t.second);
        }
        std::vector<std::pair<uint32_t, OctantWeights>>().swap(part_thick[p]);
        lvoxels.insert(lvoxels.end(), parts[p].begin(), parts[p].end());
        if (origins) origins->insert(origins->end(), part_origins[p].begin(), part_origins[p].end());
    }
    if (origins && overflow.load()) origins->clear();  // too deep to replay: a recolour rebuilds

    // Cache the direct light each lvoxel scatters (shadow rays marched through the media).
    cache_direct_light(lvoxels.size(), direct_settings, st.light_samples, kLvoxelSalt ^ 0x77ull, 256, ctx,
                       [&](size_t i, const DirectIntegrator &direct, PCG32 &rng, RayCounters &counters) {
                           Lvoxel &lv = lvoxels[i];
                           auto it = std::lower_bound(thick_index.begin(), thick_index.end(), uint32_t(i));
                           if (it == thick_index.end() || *it != uint32_t(i)) {
                               lv.S = direct.direct_light(scene, lv.center, Vec3f(0.0f), Vec3f(0, 0, 1), false, 0.0f,
                                                          rng, counters);
                               return;
                           }
                           RGB sum(0.0f);
                           float wsum = 0.0f;
                           for (int o = 0; o < 8; ++o) {
                               const float w = thick_weights[size_t(it - thick_index.begin())].w[o];
                               if (!(w > 0.0f)) continue;
                               const Vec3f c = lv.center + Vec3f((o & 1) ? 0.5f : -0.5f, (o & 2) ? 0.5f : -0.5f,
                                                                 (o & 4) ? 0.5f : -0.5f) * lv.half;
                               sum += w * direct.direct_light(scene, c, Vec3f(0.0f), Vec3f(0, 0, 1), false, 0.0f, rng,
                                                              counters);
                               wsum += w;
                           }
                           lv.S = wsum > 0.0f ? sum * (1.0f / wsum) : RGB(0.0f);
                       });

    if (stats) {
        stats->cells_visited = 0;
        for (size_t v : visited) stats->cells_visited += v;
        stats->buried = 0;
        for (size_t v : buried) stats->buried += v;
        size_t occupied = 0;
        for (const GridMedium *m : scene.active_media()) {
            const VoxelGrid &g = m->grid();
            // Voxels of empty majorant blocks are empty: only the others are classified.
            const MajorantGrid &mg = m->majorant();
            const int B = mg.block_size();
            std::vector<size_t> per_slice(g.nz(), 0);
            parallel_for(size_t(g.nz()), ctx.threads, 4, [&](size_t b, size_t e) {
                for (size_t k = b; k < e; ++k)
                    for (int j = 0; j < g.ny(); ++j)
                        for (int i = 0; i < g.nx(); ++i) {
                            if (!(mg.at(i / B, j / B, int(k) / B) > 0.0f)) {
                                i = (i / B + 1) * B - 1;  // to the next block
                                continue;
                            }
                            if (m->transfer_function().evaluate(g.at(i, j, int(k))).sigma_t > 0.0f) ++per_slice[k];
                        }
            });
            for (size_t c : per_slice) occupied += c;
        }
        stats->occupied_voxels = occupied;
    }
    return lvoxels;
}

bool recolour_lvoxels(const Scene &scene, const LvoxelSettings &st, const PreprocessContext &ctx,
                      const std::vector<LvoxelOrigin> &origins, std::vector<Lvoxel> &lvoxels) {
    if (origins.size() != lvoxels.size() || !scene.has_media()) return false;
    const LvoxelCells top(scene, st);
    std::atomic<bool> same_boxes{true};
    parallel_for(lvoxels.size(), ctx.threads, 1024, [&](size_t b, size_t e) {
        for (size_t i = b; i < e && !ctx.cancelled(); ++i) {
            // The box and its key, as the sampler's descent made them.
            const LvoxelOrigin &o = origins[i];
            Bounds3f box = top.box(o.cell);
            uint64_t key = top_cell_key(ctx.seed, o.cell);
            for (uint32_t d = 0, depth = o.path & 15u; d < depth; ++d) {
                const int octant = int((o.path >> (4 + 3 * d)) & 7u);
                box = child_box(box, octant);
                key = child_key(key, octant);
            }
            Lvoxel &lv = lvoxels[i];
            const Vec3f ext = box.extent();
            const Vec3f c = box.centroid();
            if (c.x != lv.center.x || c.y != lv.center.y || c.z != lv.center.z ||
                0.5f * std::max(ext.x, std::max(ext.y, ext.z)) != lv.half) {
                same_boxes.store(false);
                return;
            }
            lv.sigma_s = box_means(scene, box, key, st.samples).sigma_s;
        }
    });
    return same_boxes.load() && !ctx.cancelled();
}

}  // namespace lvox
