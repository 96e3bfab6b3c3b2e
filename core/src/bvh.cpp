// Binned-SAH BVH construction and stack-based traversal (front child first).
#include "lvox/bvh.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace lvox {

namespace {

struct BuildPrim {
    Bounds3f bounds;
    Vec3f centroid;
    uint32_t index;
};

constexpr int kMaxDepth = 56;

struct Builder {
    std::vector<BuildPrim> &prims;
    std::vector<BVHNode> &nodes;
    const BVHBuildSettings &settings;
    int max_depth = 0;

    uint32_t make_leaf(uint32_t node, uint32_t begin, uint32_t end) {
        if (end - begin > 65535u) throw std::logic_error("BVH leaf too large");
        nodes[node].first_prim_or_second_child = begin;
        nodes[node].prim_count = uint16_t(end - begin);
        return node;
    }

    void build(uint32_t node, uint32_t begin, uint32_t end, int depth) {
        max_depth = std::max(max_depth, depth);
        Bounds3f bounds, centroid_bounds;
        for (uint32_t i = begin; i < end; ++i) {
            bounds.expand(prims[i].bounds);
            centroid_bounds.expand(prims[i].centroid);
        }
        nodes[node].bounds = bounds;
        uint32_t count = end - begin;
        if (count <= uint32_t(settings.max_leaf_size)) { make_leaf(node, begin, end); return; }
        // Deep trees only arise from pathological input (nested scales); from kMaxDepth on, leaves
        // take what fits and larger nodes split at the median, which bounds the depth by
        // kMaxDepth + log2(triangles) and so the traversal stack.
        if (depth >= kMaxDepth) {
            if (count <= 255u) { make_leaf(node, begin, end); return; }
            int axis = centroid_bounds.max_axis();
            uint32_t mid = begin + count / 2;
            std::nth_element(prims.begin() + begin, prims.begin() + mid, prims.begin() + end,
                             [axis](const BuildPrim &a, const BuildPrim &b) { return a.centroid[axis] < b.centroid[axis]; });
            split(node, begin, mid, end, axis, depth);
            return;
        }

        // Bin centroids along the widest centroid axis and evaluate the SAH at every bin border.
        int axis = centroid_bounds.max_axis();
        float lo = centroid_bounds.lo[axis], hi = centroid_bounds.hi[axis];
        if (!(hi > lo)) {
            // All centroids coincide: split in the middle of the list (leaf size stays bounded).
            if (count <= uint32_t(4 * settings.max_leaf_size)) { make_leaf(node, begin, end); return; }
            split(node, begin, begin + count / 2, end, axis, depth);
            return;
        }
        const int nb = settings.bins;
        std::vector<Bounds3f> bin_bounds(nb);
        std::vector<uint32_t> bin_count(nb, 0);
        float scale = float(nb) / (hi - lo);
        auto bin_of = [&](const BuildPrim &p) {
            int b = int((p.centroid[axis] - lo) * scale);
            return std::clamp(b, 0, nb - 1);
        };
        for (uint32_t i = begin; i < end; ++i) {
            int b = bin_of(prims[i]);
            bin_count[b]++;
            bin_bounds[b].expand(prims[i].bounds);
        }
        std::vector<float> right_area(nb, 0.0f);
        std::vector<uint32_t> right_count(nb, 0);
        Bounds3f acc;
        uint32_t acc_count = 0;
        for (int b = nb - 1; b > 0; --b) {
            acc.expand(bin_bounds[b]);
            acc_count += bin_count[b];
            right_area[b] = acc.surface_area();
            right_count[b] = acc_count;
        }
        float best_cost = kInfinity;
        int best_split = -1;
        acc = Bounds3f{};
        acc_count = 0;
        for (int b = 0; b < nb - 1; ++b) {
            acc.expand(bin_bounds[b]);
            acc_count += bin_count[b];
            if (acc_count == 0 || right_count[b + 1] == 0) continue;
            float cost = acc.surface_area() * float(acc_count) + right_area[b + 1] * float(right_count[b + 1]);
            if (cost < best_cost) { best_cost = cost; best_split = b; }
        }
        float parent_area = bounds.surface_area();
        float leaf_cost = settings.intersection_cost * float(count);
        float split_cost = settings.traversal_cost +
                           settings.intersection_cost * best_cost / std::max(parent_area, 1e-30f);
        if (best_split < 0 || (split_cost >= leaf_cost && count <= uint32_t(settings.max_leaf_size) * 4)) {
            if (best_split < 0) { split(node, begin, begin + count / 2, end, axis, depth); return; }
            make_leaf(node, begin, end);
            return;
        }
        auto mid_it = std::partition(prims.begin() + begin, prims.begin() + end,
                                     [&](const BuildPrim &p) { return bin_of(p) <= best_split; });
        split(node, begin, uint32_t(mid_it - prims.begin()), end, axis, depth);
    }

    void split(uint32_t node, uint32_t begin, uint32_t mid, uint32_t end, int axis, int depth) {
        if (mid == begin || mid == end) mid = begin + (end - begin) / 2;
        uint32_t left = uint32_t(nodes.size());
        nodes.emplace_back();
        build(left, begin, mid, depth + 1);
        uint32_t right = uint32_t(nodes.size());
        nodes.emplace_back();
        build(right, mid, end, depth + 1);
        nodes[node].first_prim_or_second_child = right;
        nodes[node].prim_count = 0;
        nodes[node].split_axis = uint8_t(axis);
    }
};

}  // namespace

void BVH::build(TriangleSoup &soup, const BVHBuildSettings &settings) {
    // Leaves hold up to 4 x max_leaf_size triangles in a uint16 count; 255 keeps that far inside.
    if (settings.max_leaf_size < 1 || settings.max_leaf_size > 255)
        throw std::invalid_argument("max_leaf_size must be in [1, 255]");
    if (settings.bins < 2 || settings.bins > 256) throw std::invalid_argument("bins must be in [2, 256]");
    nodes_.clear();
    depth_ = 0;
    const size_t n = soup.size();
    if (n == 0) return;
    std::vector<BuildPrim> prims(n);
    for (size_t i = 0; i < n; ++i) {
        prims[i].bounds = soup.bounds(i);
        prims[i].centroid = prims[i].bounds.centroid();
        prims[i].index = uint32_t(i);
    }
    nodes_.reserve(2 * n / std::max(1, settings.max_leaf_size) + 1);
    nodes_.emplace_back();
    Builder builder{prims, nodes_, settings};
    builder.build(0, 0, uint32_t(n), 0);
    depth_ = builder.max_depth;
    nodes_.shrink_to_fit();

    // Reorder the soup so every leaf's triangles are contiguous.
    TriangleSoup sorted;
    sorted.v0.reserve(n); sorted.e1.reserve(n); sorted.e2.reserve(n); sorted.material.reserve(n);
    for (const BuildPrim &p : prims) {
        sorted.v0.push_back(soup.v0[p.index]);
        sorted.e1.push_back(soup.e1[p.index]);
        sorted.e2.push_back(soup.e2[p.index]);
        sorted.material.push_back(soup.material[p.index]);
    }
    soup = std::move(sorted);
}

namespace {

template <bool AnyHit>
TriangleHit traverse(const std::vector<BVHNode> &nodes, const TriangleSoup &soup, const Ray &ray,
                     float tmin, float tmax) {
    TriangleHit hit;
    if (nodes.empty()) return hit;
    Vec3f inv_d = safe_inverse(ray.d);
    int dir_negative[3] = {ray.d.x < 0, ray.d.y < 0, ray.d.z < 0};
    constexpr int kStackSize = 128;  // > kMaxDepth + 32 (median splits below kMaxDepth)
    uint32_t stack[kStackSize];
    int sp = 0;
    uint32_t current = 0;
    float closest = tmax;
    while (true) {
        const BVHNode &node = nodes[current];
        float t0, t1;
        if (node.bounds.intersect(ray.o, inv_d, tmin, closest, t0, t1)) {
            if (node.prim_count > 0) {
                uint32_t end = node.first_prim_or_second_child + node.prim_count;
                for (uint32_t i = node.first_prim_or_second_child; i < end; ++i) {
                    float t, b1, b2;
                    if (intersect_triangle(ray, soup.v0[i], soup.e1[i], soup.e2[i], tmin, closest, t, b1, b2)) {
                        closest = t;
                        hit.t = t; hit.b1 = b1; hit.b2 = b2; hit.prim = i;
                        if (AnyHit) return hit;
                    }
                }
                if (sp == 0) break;
                current = stack[--sp];
            } else if (dir_negative[node.split_axis]) {
                // Visit the second (far-coordinate) child first when the ray runs toward -axis.
                stack[sp++] = current + 1;
                current = node.first_prim_or_second_child;
            } else {
                stack[sp++] = node.first_prim_or_second_child;
                current = current + 1;
            }
        } else {
            if (sp == 0) break;
            current = stack[--sp];
        }
    }
    return hit;
}

}  // namespace

TriangleHit BVH::intersect(const TriangleSoup &soup, const Ray &ray, float tmin, float tmax) const {
    return traverse<false>(nodes_, soup, ray, tmin, tmax);
}

bool BVH::occluded(const TriangleSoup &soup, const Ray &ray, float tmin, float tmax) const {
    return traverse<true>(nodes_, soup, ray, tmin, tmax).valid();
}

TriangleHit BVH::intersect_brute_force(const TriangleSoup &soup, const Ray &ray, float tmin, float tmax) {
    TriangleHit hit;
    float closest = tmax;
    for (size_t i = 0; i < soup.size(); ++i) {
        float t, b1, b2;
        if (intersect_triangle(ray, soup.v0[i], soup.e1[i], soup.e2[i], tmin, closest, t, b1, b2)) {
            closest = t;
            hit.t = t; hit.b1 = b1; hit.b2 = b2; hit.prim = uint32_t(i);
        }
    }
    return hit;
}

}  // namespace lvox
