// Bounding volume hierarchy over a TriangleSoup, built with the binned surface area heuristic.
#pragma once

#include <cstdint>
#include <vector>

#include "lvox/triangle.h"

namespace lvox {

struct BVHNode {
    Bounds3f bounds;
    // Interior: first child is the next node, second child at `second_child`.
    // Leaf: triangles [first_prim, first_prim + prim_count) of the reordered soup.
    uint32_t first_prim_or_second_child = 0;
    uint16_t prim_count = 0;  // 0 for interior nodes
    uint8_t split_axis = 0;
    uint8_t pad = 0;
};

struct BVHBuildSettings {
    int max_leaf_size = 4;
    int bins = 16;
    float traversal_cost = 1.0f;
    float intersection_cost = 1.0f;
};

class BVH {
  public:
    // Builds over `soup`, reordering its triangles in place (materials move with them).
    void build(TriangleSoup &soup, const BVHBuildSettings &settings = {});

    // Closest hit with t in (tmin, tmax).
    TriangleHit intersect(const TriangleSoup &soup, const Ray &ray, float tmin, float tmax) const;
    // Any hit with t in (tmin, tmax): the shadow-ray query.
    bool occluded(const TriangleSoup &soup, const Ray &ray, float tmin, float tmax) const;

    // Reference: tests every triangle (used by tests to check the BVH).
    static TriangleHit intersect_brute_force(const TriangleSoup &soup, const Ray &ray, float tmin, float tmax);

    Bounds3f bounds() const { return nodes_.empty() ? Bounds3f{} : nodes_[0].bounds; }
    size_t node_count() const { return nodes_.size(); }
    size_t bytes() const { return nodes_.capacity() * sizeof(BVHNode); }
    int depth() const { return depth_; }

  private:
    std::vector<BVHNode> nodes_;
    int depth_ = 0;
};

}  // namespace lvox
