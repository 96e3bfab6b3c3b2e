// One octree over surfels and lvoxels (thesis 4.5.1), cast into by gather rays.
//
// Traversal is front to back by the entry distance of each node's bounds (a priority queue, so the
// order holds even where loose nodes overlap): every lvoxel met multiplies the ray's transmittance
// and adds the light it scatters, and the first opaque surfel ends the ray. Each node keeps a
// far-field aggregate, used in place of its subtree once the node's solid angle falls under the
// cut (Christensen's cut, tied to the solid angle one gather ray stands for, as Buchholz does):
//  - surfels: their projected area and projected area x radiance as ambient cubes (six axis
//    directions, blended by |v_axis|; exact for axis-aligned and single-normal clusters), so the
//    cluster is a partly covering element of coverage A(v) / (projected area of its cover box, the
//    bounds of the surfels' square tiles: a closed patch covers its box fully, so clusters of a
//    closed wall let no light through, which they would against the inflated discs' bounds). Only
//    nearly flat clusters are used whole: a crease or corner inside a node would leak through it;
//  - lvoxels: sigma_t and sigma_s * S averaged over the node's box, i.e. the cluster is one
//    homogeneous box that keeps the cluster's total extinction (and scattered power), attenuating
//    by the chord through the box. Exact for a homogeneous cluster, and it never lets light through
//    a dense cluster that its lvoxels would have stopped on average.
#pragma once

#include <algorithm>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "lvox/integrator.h"
#include "lvox/pointcloud/lvoxel.h"
#include "lvox/pointcloud/surfel.h"

namespace lvox {

struct OctreeNode {
    Bounds3f bounds;          // tight bounds of every element below (discs and boxes)
    Bounds3f cover;           // bounds of the surfels' own area (square tiles, not the inflated discs)
    uint32_t first = 0;       // inner node: index of the first child; leaf: first item
    uint16_t count = 0;       // children (inner) or items (leaf)
    uint8_t leaf = 0;
    uint8_t has_surfels = 0;
    float flatness = 1.0f;    // |sum of area x normal| / sum of area: 1 for a flat patch; a crease is less
    float area_cube[6] = {};  // projected surfel area seen from +x, -x, +y, -y, +z, -z
    RGB power_cube[6];        // projected area x outgoing radiance, same directions
    RGB sigma_t{0.0f};        // lvoxel extinction averaged over `bounds`
    RGB emission{0.0f};       // lvoxel sigma_s * S averaged over `bounds`
};

// What traversal reads of a node, kept apart from the aggregates (32 bytes: a ray visiting a node's
// children touches one or two cache lines, not eight big nodes).
struct TraversalNode {
    Bounds3f bounds;
    uint32_t first = 0;
    uint16_t count = 0;
    uint8_t leaf = 0;
    uint8_t clusterable = 0;  // an inner node whose aggregate may stand for it (flat or volume-only)
};

// The bounds of four of an inner node's children, axis by axis, so that traversal tests four at a
// time (SSE2, the x86-64 baseline); a node of more than four children has two blocks.
struct ChildBoxes {
    alignas(16) float lo[3][4];
    alignas(16) float hi[3][4];
};

// A ray against the four children of a block, of which `lanes` (1 to 4) are real: bit l set when child
// l is hit, with its entry and exit distances in t0[l], t1[l]; lane for lane Bounds3f::intersect(o,
// inv_d, 0, tmax), the same results (its NaN rule included: min/max take their operands in the order
// that keeps the old bound for a NaN slab; as the bounds only tighten axis by axis, one test at the end
// equals its early exits). Lanes from `lanes` on are clear.
inline int intersect_four_children(const ChildBoxes &cb, uint32_t lanes, const Vec3f &o, const Vec3f &inv_d,
                                   float tmax, float t0[4], float t1[4]) {
#if defined(__SSE2__)
    __m128 lo = _mm_setzero_ps(), hi = _mm_set1_ps(tmax);
    for (int a = 0; a < 3; ++a) {
        const __m128 oa = _mm_set1_ps(o[a]), inv = _mm_set1_ps(inv_d[a]);
        const __m128 tn = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(cb.lo[a]), oa), inv);
        const __m128 tf = _mm_mul_ps(_mm_sub_ps(_mm_load_ps(cb.hi[a]), oa), inv);
        lo = _mm_max_ps(_mm_min_ps(tf, tn), lo);  // the swap, then the tighter entry
        hi = _mm_min_ps(_mm_max_ps(tn, tf), hi);
    }
    _mm_storeu_ps(t0, lo);
    _mm_storeu_ps(t1, hi);
    return ~_mm_movemask_ps(_mm_cmpgt_ps(lo, hi)) & ((1 << lanes) - 1);
#else
    int hits = 0;
    for (uint32_t l = 0; l < lanes; ++l) {
        Bounds3f b{{cb.lo[0][l], cb.lo[1][l], cb.lo[2][l]}, {cb.hi[0][l], cb.hi[1][l], cb.hi[2][l]}};
        if (b.intersect(o, inv_d, 0.0f, tmax, t0[l], t1[l])) hits |= 1 << l;
    }
    return hits;
#endif
}

// What traversal tests of a leaf's element, stored in leaf order (32 bytes): a leaf's items are
// contiguous here, where the surfels and lvoxels themselves lie in the samplers' order (each item was a
// cache miss of its own). The element itself is read only once the ray hits it.
struct LeafItem {
    Vec3f p;             // surfel centre, or lvoxel centre
    float extent = 0;    // surfel disc radius, or lvoxel half edge
    Vec3f n;             // surfel normal (unused for lvoxels)
    uint32_t item = 0;   // index into the surfels, or into the lvoxels with kLvoxelBit set
};
static_assert(sizeof(LeafItem) == 32, "a leaf of 8 items in 4 cache lines");

// How one gather ray is cast.
struct CloudQuery {
    float surfel_tmin = 0.0f;       // surfels nearer than this are skipped (the near field was traced exactly)
    float tmax = kInfinity;         // an exact surface hit there ends the ray
    float cut_solid_angle = 0.0f;   // a node smaller than this (seen from the origin) is used whole; 0: never
    bool lvoxels = true;            // false: the cloud is surfels only (media ignored)
    float min_transmittance = 1e-3f;  // the ray ends once everything behind is attenuated below this
};

struct CloudResult {
    RGB L_volume{0.0f};   // light from lvoxels and partly covering clusters, attenuated from the origin
    RGB T{1.0f};          // transmittance from the origin to where the ray ended
    RGB L_surface{0.0f};  // radiance of the opaque surfel that ended the ray (not attenuated)
    float t_surface = kInfinity;
    bool hit_surface = false;
    uint32_t surfel = UINT32_MAX;  // the surfel that ended the ray, if one did
    RGB L() const { return L_volume + T * L_surface; }
};

class PointOctree {
  public:
    PointOctree() = default;
    // Builds over the given elements (kept by reference: they must outlive the tree). Parallel over
    // the root's octants; the tree is the same for any thread count.
    // `cancel`, when given and set, cuts the build short (the tree is then unusable and left empty).
    void build(const std::vector<Surfel> &surfels, const std::vector<Lvoxel> &lvoxels, int threads,
               int max_leaf = 8, const std::atomic<bool> *cancel = nullptr);

    CloudResult trace(const Ray &ray, const CloudQuery &query, RayCounters &counters) const;
    // The lvoxel containing p, or nullptr.
    const Lvoxel *lvoxel_at(const Vec3f &p) const;

    size_t node_count() const { return nodes_.size(); }
    size_t bytes() const {
        return nodes_.capacity() * sizeof(OctreeNode) + hot_.capacity() * sizeof(TraversalNode) +
               leaf_items_.capacity() * sizeof(LeafItem) + child_boxes_.capacity() * sizeof(ChildBoxes) +
               child_boxes_of_.capacity() * sizeof(uint32_t);
    }
    int depth() const { return depth_; }
    const std::vector<OctreeNode> &nodes() const { return nodes_; }
    static constexpr uint32_t kLvoxelBit = 0x80000000u;  // set on items that index lvoxels

  private:
    const std::vector<Surfel> *surfels_ = nullptr;
    const std::vector<Lvoxel> *lvoxels_ = nullptr;
    std::vector<OctreeNode> nodes_;
    std::vector<TraversalNode> hot_;
    std::vector<uint32_t> items_;       // the leaves' items while building (then in leaf_items_)
    std::vector<LeafItem> leaf_items_;  // the leaves' items, with what traversal tests of each
    std::vector<ChildBoxes> child_boxes_;
    std::vector<uint32_t> child_boxes_of_;  // per node: its children's first block in child_boxes_ (inner nodes)
    void make_traversal_nodes();
    int depth_ = 0;
};

}  // namespace lvox
