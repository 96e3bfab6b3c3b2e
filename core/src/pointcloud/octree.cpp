#include "lvox/pointcloud/octree.h"

#include <algorithm>
#include <cmath>

#include "lvox/parallel.h"

namespace lvox {

namespace {

struct Element {
    Vec3f center;
    Bounds3f bounds;
    Bounds3f cover;
    uint32_t item;
};

// Sums a node aggregates before normalisation: extinction and emission times volume.
struct Sums {
    RGB sigma_vol{0.0f}, emission_vol{0.0f};
    Vec3f area_normal{0.0f};
    float area = 0.0f;
};

float box_volume(const Bounds3f &b) {
    Vec3f e = b.extent();
    return std::max(0.0f, e.x) * std::max(0.0f, e.y) * std::max(0.0f, e.z);
}

// The disc's bounds: per axis, r * sqrt(1 - n_axis^2).
Bounds3f disc_bounds(const Surfel &s) {
    Vec3f r(s.radius * std::sqrt(std::max(0.0f, 1.0f - s.n.x * s.n.x)),
            s.radius * std::sqrt(std::max(0.0f, 1.0f - s.n.y * s.n.y)),
            s.radius * std::sqrt(std::max(0.0f, 1.0f - s.n.z * s.n.z)));
    return {s.p - r, s.p + r};
}

// The surfel's square tile of its own area, in its plane (what clusters count as covered).
Bounds3f tile_bounds(const Surfel &s) {
    float h = 0.5f * std::sqrt(std::max(s.area, 0.0f));
    Vec3f r(h * std::sqrt(std::max(0.0f, 1.0f - s.n.x * s.n.x)), h * std::sqrt(std::max(0.0f, 1.0f - s.n.y * s.n.y)),
            h * std::sqrt(std::max(0.0f, 1.0f - s.n.z * s.n.z)));
    return {s.p - r, s.p + r};
}

struct Builder {
    const std::vector<Surfel> &surfels;
    const std::vector<Lvoxel> &lvoxels;
    int max_leaf;
    const std::atomic<bool> *cancel = nullptr;
    std::vector<OctreeNode> nodes;
    std::vector<uint32_t> items;
    std::vector<Sums> sums;
    int depth = 0;

    void add_to_aggregate(OctreeNode &node, Sums &sum, uint32_t item) const {
        if (item & PointOctree::kLvoxelBit) {
            const Lvoxel &lv = lvoxels[item & ~PointOctree::kLvoxelBit];
            float vol = 8.0f * lv.half * lv.half * lv.half;
            sum.sigma_vol += lv.sigma_t * vol;
            sum.emission_vol += lv.sigma_s * lv.S * vol;
            return;
        }
        const Surfel &s = surfels[item];
        node.has_surfels = 1;
        sum.area_normal += s.n * s.area;
        sum.area += s.area;
        for (int k = 0; k < 6; ++k) {
            float c = s.n[k / 2] * ((k & 1) ? -1.0f : 1.0f);  // cosine between the normal and axis direction k
            node.area_cube[k] += s.area * std::fabs(c);
            node.power_cube[k] += (c > 0.0f ? s.L_front : s.L_back) * (s.area * std::fabs(c));
        }
    }

    void finish(OctreeNode &node, const Sums &sum) const {
        node.flatness = sum.area > 0.0f ? length(sum.area_normal) / sum.area : 1.0f;
        float vol = box_volume(node.bounds);
        if (vol > 0.0f) {
            node.sigma_t = sum.sigma_vol * (1.0f / vol);
            node.emission = sum.emission_vol * (1.0f / vol);
        }
    }

    // Builds node `at` (already allocated) over el[0, n) inside the cube (c, half).
    void build(uint32_t at, Element *el, size_t n, Vec3f c, float half, int d) {
        depth = std::max(depth, d);
        bool stop = n > 4096 && cancel && cancel->load(std::memory_order_relaxed);
        if (n <= size_t(max_leaf) || d >= 24 || stop) {
            OctreeNode &node = nodes[at];
            Sums sum;
            node.leaf = 1;
            node.first = uint32_t(items.size());
            node.count = uint16_t(std::min<size_t>(n, 0xffff));
            for (size_t i = 0; i < node.count; ++i) {
                items.push_back(el[i].item);
                node.bounds.expand(el[i].bounds);
                if (!(el[i].item & PointOctree::kLvoxelBit)) node.cover.expand(el[i].cover);
                add_to_aggregate(node, sum, el[i].item);
            }
            clip_cover(node, c, half);
            finish(node, sum);
            sums[at] = sum;
            return;
        }
        // Bucket the elements by the octant of their centre (counting sort, stable).
        size_t count[8] = {};
        auto octant = [&](const Vec3f &p) { return (p.x >= c.x ? 1 : 0) | (p.y >= c.y ? 2 : 0) | (p.z >= c.z ? 4 : 0); };
        for (size_t i = 0; i < n; ++i) count[octant(el[i].center)]++;
        size_t start[9] = {0};
        for (int o = 0; o < 8; ++o) start[o + 1] = start[o] + count[o];
        std::vector<Element> tmp(n);
        size_t fill[8];
        std::copy(start, start + 8, fill);
        for (size_t i = 0; i < n; ++i) tmp[fill[octant(el[i].center)]++] = el[i];
        std::copy(tmp.begin(), tmp.end(), el);
        tmp.clear();
        tmp.shrink_to_fit();
        int children = 0;
        for (int o = 0; o < 8; ++o) children += count[o] > 0;
        uint32_t first = uint32_t(nodes.size());
        nodes.resize(nodes.size() + children);
        sums.resize(nodes.size());
        nodes[at].first = first;
        nodes[at].count = uint16_t(children);
        float h = 0.5f * half;
        int j = 0;
        for (int o = 0; o < 8; ++o) {
            if (!count[o]) continue;
            Vec3f cc(c.x + ((o & 1) ? h : -h), c.y + ((o & 2) ? h : -h), c.z + ((o & 4) ? h : -h));
            build(first + j, el + start[o], count[o], cc, h, d + 1);
            ++j;
        }
        combine(at);
        clip_cover(nodes[at], c, half);
    }

    // The tiles of the surfels whose centres lie in a node's octree cell partition the surface
    // there, so the cell clips the cover box: neighbouring clusters of one wall then abut exactly.
    static void clip_cover(OctreeNode &node, const Vec3f &c, float half) {
        if (!node.has_surfels) return;
        node.cover.lo = max(node.cover.lo, c - Vec3f(half));
        node.cover.hi = min(node.cover.hi, c + Vec3f(half));
    }

    void combine(uint32_t at) {
        OctreeNode &node = nodes[at];
        Sums sum;
        for (uint32_t ci = node.first; ci < node.first + node.count; ++ci) {
            const OctreeNode &ch = nodes[ci];
            node.bounds.expand(ch.bounds);
            if (ch.has_surfels) node.cover.expand(ch.cover);
            node.has_surfels |= ch.has_surfels;
            for (int k = 0; k < 6; ++k) {
                node.area_cube[k] += ch.area_cube[k];
                node.power_cube[k] += ch.power_cube[k];
            }
            sum.sigma_vol += sums[ci].sigma_vol;
            sum.emission_vol += sums[ci].emission_vol;
            sum.area_normal += sums[ci].area_normal;
            sum.area += sums[ci].area;
        }
        finish(node, sum);
        sums[at] = sum;
    }
};

// Ray against an lvoxel box. Lvoxels tile space, so a ray running exactly along a face shared by
// two of them must pass through one, not both: boxes are half-open [lo, hi) on axes the ray does
// not move along.
bool intersect_lvoxel(const Bounds3f &b, const Ray &ray, const Vec3f &inv_d, float tmax, float &t0, float &t1) {
    for (int a = 0; a < 3; ++a)
        if (ray.d[a] == 0.0f && !(ray.o[a] >= b.lo[a] && ray.o[a] < b.hi[a])) return false;
    return b.intersect(ray.o, inv_d, 0.0f, tmax, t0, t1) && t1 > t0;
}

// A binary min-heap (by T::operator<, inverted) with inline storage that spills to the heap
// only for rays that meet unusually many nodes at once.
template <typename T, int N>
class SmallHeap {
  public:
    bool empty() const { return size_ == 0; }
    const T &top() const { return data()[0]; }
    void push(const T &v) {
        if (size_ == N && spill_.empty()) spill_.assign(inline_, inline_ + N);
        if (!spill_.empty() || size_ >= N) {
            spill_.push_back(v);
            ++size_;
            std::push_heap(spill_.begin(), spill_.end());
            return;
        }
        inline_[size_++] = v;
        std::push_heap(inline_, inline_ + size_);
    }
    T pop() {
        T *d = data();
        std::pop_heap(d, d + size_);
        T v = d[--size_];
        if (!spill_.empty()) spill_.pop_back();
        return v;
    }

  private:
    T *data() { return spill_.empty() ? inline_ : spill_.data(); }
    const T *data() const { return spill_.empty() ? inline_ : spill_.data(); }
    T inline_[N];
    std::vector<T> spill_;
    int size_ = 0;
};

}  // namespace

void PointOctree::build(const std::vector<Surfel> &surfels, const std::vector<Lvoxel> &lvoxels, int threads,
                        int max_leaf, const std::atomic<bool> *cancel) {
    surfels_ = &surfels;
    lvoxels_ = &lvoxels;
    nodes_.clear();
    hot_.clear();
    items_.clear();
    leaf_items_.clear();
    child_boxes_.clear();
    child_boxes_of_.clear();
    depth_ = 0;
    const size_t n = surfels.size() + lvoxels.size();
    if (n == 0) return;
    std::vector<Element> el(n);
    Bounds3f centers;
    parallel_for(n, threads, 65536, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) {
            if (i < surfels.size()) {
                el[i] = {surfels[i].p, disc_bounds(surfels[i]), tile_bounds(surfels[i]), uint32_t(i)};
            } else {
                const Lvoxel &lv = lvoxels[i - surfels.size()];
                el[i] = {lv.center, lv.box(), Bounds3f{}, uint32_t(i - surfels.size()) | kLvoxelBit};
            }
        }
    });
    for (const Element &e : el) centers.expand(e.center);
    Vec3f c = centers.centroid();
    float half = 0.5f * max_component(centers.extent()) * 1.0001f + 1e-6f;

    Builder root{surfels, lvoxels, max_leaf, cancel, {}, {}, {}, 0};
    root.nodes.resize(1);
    root.sums.resize(1);
    if (n <= size_t(max_leaf)) {
        root.build(0, el.data(), n, c, half, 0);
        nodes_ = std::move(root.nodes);
        items_ = std::move(root.items);
        make_traversal_nodes();
        return;
    }
    // The root's octants become independent subtrees, built in parallel and then stitched: root
    // first, its children next (contiguous), then each subtree's other nodes in octant order.
    auto octant = [&](const Vec3f &p) { return (p.x >= c.x ? 1 : 0) | (p.y >= c.y ? 2 : 0) | (p.z >= c.z ? 4 : 0); };
    std::vector<Element> sorted(n);
    size_t count[8] = {}, start[9] = {0};
    for (const Element &e : el) count[octant(e.center)]++;
    for (int o = 0; o < 8; ++o) start[o + 1] = start[o] + count[o];
    {
        size_t fill[8];
        std::copy(start, start + 8, fill);
        for (const Element &e : el) sorted[fill[octant(e.center)]++] = e;
    }
    el.clear();
    el.shrink_to_fit();
    std::vector<int> octs;
    for (int o = 0; o < 8; ++o)
        if (count[o]) octs.push_back(o);
    std::vector<Builder> subs;
    for (size_t s = 0; s < octs.size(); ++s) subs.push_back(Builder{surfels, lvoxels, max_leaf, cancel, {}, {}, {}, 0});
    float h = 0.5f * half;
    parallel_for(octs.size(), threads, 1, [&](size_t b, size_t e) {
        for (size_t s = b; s < e; ++s) {
            int o = octs[s];
            Vec3f cc(c.x + ((o & 1) ? h : -h), c.y + ((o & 2) ? h : -h), c.z + ((o & 4) ? h : -h));
            subs[s].nodes.resize(1);
            subs[s].sums.resize(1);
            subs[s].build(0, sorted.data() + start[o], count[o], cc, h, 1);
        }
    });
    const uint32_t k = uint32_t(octs.size());
    size_t total_nodes = 1 + k, total_items = 0;
    for (const Builder &b : subs) {
        total_nodes += b.nodes.size() - 1;
        total_items += b.items.size();
    }
    nodes_.assign(total_nodes, OctreeNode{});
    items_.reserve(total_items);
    root.nodes.assign(total_nodes, OctreeNode{});
    root.sums.assign(total_nodes, Sums{});
    uint32_t node_off = 1 + k;
    for (uint32_t s = 0; s < k; ++s) {
        Builder &b = subs[s];
        uint32_t item_off = uint32_t(items_.size());
        items_.insert(items_.end(), b.items.begin(), b.items.end());
        auto remap = [&](uint32_t local) { return local == 0 ? 1 + s : node_off + local - 1; };
        for (uint32_t j = 0; j < b.nodes.size(); ++j) {
            OctreeNode node = b.nodes[j];
            node.first = node.leaf ? node.first + item_off : remap(node.first);
            root.nodes[remap(j)] = node;
            root.sums[remap(j)] = b.sums[j];
        }
        node_off += uint32_t(b.nodes.size()) - 1;
        root.depth = std::max(root.depth, b.depth);
    }
    root.nodes[0].first = 1;
    root.nodes[0].count = uint16_t(k);
    root.combine(0);
    nodes_ = std::move(root.nodes);
    depth_ = root.depth;
    if (cancel && cancel->load()) {
        nodes_.clear();
        items_.clear();
    }
    make_traversal_nodes();
}

void PointOctree::make_traversal_nodes() {
    // Only nearly flat surfel clusters are used whole: a crease or corner inside a node would leak.
    constexpr float kMinFlatness = 0.95f;
    hot_.resize(nodes_.size());
    for (size_t i = 0; i < nodes_.size(); ++i) {
        const OctreeNode &n = nodes_[i];
        TraversalNode &h = hot_[i];
        h.bounds = n.bounds;
        h.first = n.first;
        h.count = n.count;
        h.leaf = n.leaf;
        // Leaves are cheap to trace exactly, and their few surfels say little about coverage.
        h.clusterable = i != 0 && !n.leaf && (!n.has_surfels || n.flatness > kMinFlatness);
    }
    child_boxes_.clear();
    child_boxes_of_.assign(nodes_.size(), UINT32_MAX);
    for (size_t i = 0; i < nodes_.size(); ++i) {
        const OctreeNode &n = nodes_[i];
        if (n.leaf) continue;
        child_boxes_of_[i] = uint32_t(child_boxes_.size());
        for (uint32_t k = 0; k < n.count; k += 4) {
            ChildBoxes cb{};
            for (uint32_t l = 0; l < 4 && k + l < n.count; ++l)
                for (int a = 0; a < 3; ++a) {
                    cb.lo[a][l] = nodes_[n.first + k + l].bounds.lo[a];
                    cb.hi[a][l] = nodes_[n.first + k + l].bounds.hi[a];
                }
            child_boxes_.push_back(cb);
        }
    }
    leaf_items_.resize(items_.size());
    for (size_t i = 0; i < items_.size(); ++i) {
        const uint32_t item = items_[i];
        LeafItem &li = leaf_items_[i];
        li.item = item;
        if (item & kLvoxelBit) {
            const Lvoxel &lv = (*lvoxels_)[item & ~kLvoxelBit];
            li.p = lv.center;
            li.extent = lv.half;
        } else {
            const Surfel &sf = (*surfels_)[item];
            li.p = sf.p;
            li.extent = sf.radius;
            li.n = sf.n;
        }
    }
    items_.clear();  // held by leaf_items_ now
    items_.shrink_to_fit();
}

CloudResult PointOctree::trace(const Ray &ray, const CloudQuery &q, RayCounters &counters) const {
    CloudResult r;
    if (hot_.empty()) return r;
    counters.cloud_rays++;
    const Vec3f inv_d = safe_inverse(ray.d);
    float t_opaque = q.tmax;
    uint32_t surfel_hit = UINT32_MAX;
    bool surfel_front = true;

    // Nodes to visit (min-heap by entry distance) and hits waiting to be composited in order.
    struct Visit {
        float t, t_exit;  // where the ray enters and leaves the node's bounds
        uint32_t node;
        bool operator<(const Visit &o) const { return t > o.t; }
    };
    struct Pending {
        float t0, t1;
        uint32_t ref;
        bool cluster;
        bool operator<(const Pending &o) const { return t0 > o.t0; }
    };
    // Scratch heaps on the stack (thread-local storage costs a call per access in a shared library).
    SmallHeap<Visit, 192> visits;
    SmallHeap<Pending, 128> pending;

    const Vec3f v = -ray.d;  // direction toward the origin, as seen from what the ray hits
    bool done = false;
    auto composite = [&](const Pending &p) {
        float t0 = std::max(p.t0, 0.0f), t1 = std::min(p.t1, t_opaque);
        // A cluster of coplanar surfels has a flat box: its chord may be of zero length.
        if (p.cluster ? !(t1 >= t0) : !(t1 > t0)) return;
        float l = t1 - t0;
        if (!p.cluster) {
            RGB em, tr;
            (*lvoxels_)[p.ref].chord(l, em, tr);
            r.L_volume += r.T * em;
            r.T *= tr;
            counters.cloud_leaf_hits++;
        } else {
            const OctreeNode &node = nodes_[p.ref];
            counters.cloud_cluster_hits++;
            if (max_component(node.sigma_t) > 0.0f) {
                Lvoxel agg;
                agg.sigma_t = node.sigma_t;
                agg.sigma_s = node.emission;  // sigma_s * S folded into one factor
                agg.S = RGB(1.0f);
                RGB em, tr;
                agg.chord(l, em, tr);
                r.L_volume += r.T * em;
                r.T *= tr;
            }
            float c0, c1;
            if (node.has_surfels && node.cover.intersect(ray.o, inv_d, 0.0f, t_opaque, c0, c1)) {
                float w[3] = {std::fabs(v.x), std::fabs(v.y), std::fabs(v.z)};
                float A = 0.0f;
                RGB P(0.0f);
                for (int a = 0; a < 3; ++a) {
                    int k = 2 * a + ((&v.x)[a] >= 0.0f ? 0 : 1);
                    A += w[a] * node.area_cube[k];
                    P += node.power_cube[k] * w[a];
                }
                Vec3f e = node.cover.extent();
                float S = w[0] * e.y * e.z + w[1] * e.x * e.z + w[2] * e.x * e.y;
                if (A > 0.0f) {
                    float alpha = S > 1e-30f ? std::min(1.0f, A / S) : 1.0f;
                    r.L_volume += r.T * P * (alpha / A);
                    r.T *= (1.0f - alpha);
                }
            }
        }
        if (max_component(r.T) < q.min_transmittance) done = true;
    };
    // Composites the waiting hits that start before t_limit and end before it too (a hit still
    // open at t_limit waits: a surfel found later inside it must clip it).
    auto composite_until = [&](float t_limit) {
        while (!pending.empty() && !done) {
            const Pending &top = pending.top();
            if (!(top.t0 < t_limit && top.t1 <= t_limit)) break;
            composite(pending.pop());
        }
    };

    float t0, t1;
    if (hot_[0].bounds.intersect(ray.o, inv_d, 0.0f, t_opaque, t0, t1)) visits.push({t0, t1, 0});
    while (!visits.empty() && !done) {
        Visit vis = visits.pop();
        if (vis.t >= t_opaque) break;
        composite_until(vis.t);
        if (done) break;
        const TraversalNode &node = hot_[vis.node];
        // Far field: the whole node stands in for its subtree (d > 1.5 R and pi R^2 < cut d^2, squared:
        // no square roots in the hottest loop).
        if (q.cut_solid_angle > 0.0f && node.clusterable) {
            Vec3f e = node.bounds.extent();
            float R2 = 0.25f * dot(e, e);
            Vec3f c = node.bounds.centroid() - ray.o;
            float d2 = dot(c, c);
            if (d2 > 2.25f * R2 && kPi * R2 < q.cut_solid_angle * d2) {
                pending.push({vis.t, std::min(vis.t_exit, t_opaque), vis.node, true});
                continue;
            }
        }
        if (node.leaf) {
            for (uint32_t i = node.first; i < node.first + node.count; ++i) {
                const LeafItem &it = leaf_items_[i];
                if (it.item & kLvoxelBit) {
                    if (!q.lvoxels) continue;
                    const Bounds3f box{it.p - Vec3f(it.extent), it.p + Vec3f(it.extent)};  // Lvoxel::box()
                    if (intersect_lvoxel(box, ray, inv_d, t_opaque, t0, t1))
                        pending.push({t0, t1, it.item & ~kLvoxelBit, false});
                    continue;
                }
                float denom = dot(ray.d, it.n);
                if (std::fabs(denom) < 1e-8f) continue;
                float t = dot(it.p - ray.o, it.n) / denom;
                if (!(t > q.surfel_tmin && t < t_opaque)) continue;
                Vec3f off = ray.o + ray.d * t - it.p;
                if (dot(off, off) >= it.extent * it.extent) continue;
                t_opaque = t;
                surfel_hit = it.item;
                surfel_front = denom < 0.0f;
            }
            continue;
        }
        const ChildBoxes *cb = &child_boxes_[child_boxes_of_[vis.node]];
        for (uint32_t k = 0; k < node.count; k += 4, ++cb) {
            float lo[4], hi[4];
            const int hits = intersect_four_children(*cb, std::min<uint32_t>(4, node.count - k), ray.o, inv_d, t_opaque,
                                                     lo, hi);
            for (int l = 0; hits >> l; ++l)
                if (hits & (1 << l)) visits.push({lo[l], hi[l], node.first + k + uint32_t(l)});
        }
    }
    // Whatever still waits lies in front of the opaque hit (or the ray left the cloud).
    while (!pending.empty() && !done) composite(pending.pop());
    if (done) {
        r.T = RGB(0.0f);
        return r;
    }
    if (surfel_hit != UINT32_MAX) {
        const Surfel &s = (*surfels_)[surfel_hit];
        r.L_surface = surfel_front ? s.L_front : s.L_back;
        r.hit_surface = true;
        r.t_surface = t_opaque;
        r.surfel = surfel_hit;
        counters.cloud_leaf_hits++;
    }
    return r;
}

const Lvoxel *PointOctree::lvoxel_at(const Vec3f &p) const {
    if (hot_.empty() || !hot_[0].bounds.contains(p)) return nullptr;
    uint32_t stack[64 * 8];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
        const TraversalNode &node = hot_[stack[--top]];
        if (node.leaf) {
            for (uint32_t i = node.first; i < node.first + node.count; ++i) {
                uint32_t item = leaf_items_[i].item;
                if (!(item & kLvoxelBit)) continue;
                const Lvoxel &lv = (*lvoxels_)[item & ~kLvoxelBit];
                if (lv.box().contains(p)) return &lv;
            }
            continue;
        }
        for (uint32_t ci = node.first; ci < node.first + node.count; ++ci)
            if (hot_[ci].bounds.contains(p) && top < 64 * 8) stack[top++] = ci;
    }
    return nullptr;
}

}  // namespace lvox
