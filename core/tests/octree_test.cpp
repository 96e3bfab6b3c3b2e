// The point-cloud octree: front-to-back compositing over thousands of lvoxels (past the traversal's
// inline scratch storage), opaque surfels ending rays, the half-open lvoxel faces, clusters.
#include <gtest/gtest.h>

#include <cmath>

#include "lvox/pointcloud/octree.h"

using namespace lvox;

namespace {

// n unit lvoxels in a row along +x from x = 0, lvoxel i with extinction sigma and source S = i + 1.
std::vector<Lvoxel> row_of_lvoxels(int n, float sigma) {
    std::vector<Lvoxel> out(n);
    for (int i = 0; i < n; ++i) {
        out[i].center = Vec3f(float(i) + 0.5f, 0.5f, 0.5f);
        out[i].half = 0.5f;
        out[i].sigma_t = RGB(sigma);
        out[i].sigma_s = RGB(sigma);
        out[i].S = RGB(float(i + 1));
    }
    return out;
}

// Shuffles deterministically so that the build order is not the ray order.
template <typename T>
void shuffle(std::vector<T> &v) {
    PCG32 rng(7, 1);
    for (size_t i = v.size() - 1; i > 0; --i) std::swap(v[i], v[rng.next_u32() % (i + 1)]);
}

}  // namespace

TEST(PointOctree, CompositesThousandsOfLvoxelsFrontToBack) {
    const int n = 3000;
    const float sigma = 0.002f;
    std::vector<Lvoxel> lv = row_of_lvoxels(n, sigma);
    shuffle(lv);
    std::vector<Surfel> none;
    PointOctree tree;
    tree.build(none, lv, 2);
    RayCounters counters;
    CloudQuery q;
    q.min_transmittance = 0.0f;
    CloudResult r = tree.trace(Ray{Vec3f(-1.0f, 0.5f, 0.5f), Vec3f(1, 0, 0)}, q, counters);
    // Sequential reference: L = sum_i T_i * S_i (1 - e^-sigma), T_i = e^-(i sigma).
    double T = 1.0, L = 0.0;
    for (int i = 0; i < n; ++i) {
        L += T * double(i + 1) * (1.0 - std::exp(-double(sigma)));
        T *= std::exp(-double(sigma));
    }
    EXPECT_NEAR(r.T.x, T, 1e-4 * T);
    EXPECT_NEAR(r.L_volume.x, L, 1e-3 * L);
    EXPECT_EQ(counters.cloud_leaf_hits, uint64_t(n));
    // Backwards the order of the sources reverses, and so does what the ray collects.
    CloudResult back = tree.trace(Ray{Vec3f(n + 1.0f, 0.5f, 0.5f), Vec3f(-1, 0, 0)}, q, counters);
    EXPECT_NEAR(back.T.x, T, 1e-4 * T);
    EXPECT_GT(back.L_volume.x, 1.5f * r.L_volume.x);
}

TEST(PointOctree, AnOpaqueSurfelEndsTheRayAndClipsTheLvoxelItSitsIn) {
    std::vector<Lvoxel> lv = row_of_lvoxels(10, 0.5f);
    std::vector<Surfel> s(1);
    s[0].p = Vec3f(4.25f, 0.5f, 0.5f);  // inside lvoxel 4, a quarter in
    s[0].n = Vec3f(-1, 0, 0);
    s[0].radius = 0.3f;
    s[0].area = 0.1f;
    s[0].L_front = RGB(2.0f);
    s[0].L_back = RGB(100.0f);
    PointOctree tree;
    tree.build(s, lv, 1);
    RayCounters counters;
    CloudQuery q;
    q.min_transmittance = 0.0f;
    CloudResult r = tree.trace(Ray{Vec3f(-1.0f, 0.5f, 0.5f), Vec3f(1, 0, 0)}, q, counters);
    ASSERT_TRUE(r.hit_surface);
    EXPECT_NEAR(r.t_surface, 5.25f, 1e-4f);
    EXPECT_FLOAT_EQ(r.L_surface.x, 2.0f);  // the side facing the ray
    EXPECT_NEAR(r.T.x, std::exp(-0.5f * 4.25f), 1e-5f);
}

TEST(PointOctree, ARayAlongASharedFaceCrossesOneLvoxelNotBoth) {
    // Two rows stacked in y, touching at y = 1; a ray exactly in that plane.
    std::vector<Lvoxel> lv = row_of_lvoxels(8, 0.1f);
    std::vector<Lvoxel> upper = row_of_lvoxels(8, 0.1f);
    for (auto &l : upper) l.center.y += 1.0f;
    lv.insert(lv.end(), upper.begin(), upper.end());
    std::vector<Surfel> none;
    PointOctree tree;
    tree.build(none, lv, 1);
    RayCounters counters;
    CloudQuery q;
    CloudResult r = tree.trace(Ray{Vec3f(-1.0f, 1.0f, 0.5f), Vec3f(1, 0, 0)}, q, counters);
    EXPECT_NEAR(r.T.x, std::exp(-0.1f * 8.0f), 1e-5f);
}

TEST(PointOctree, AFarFlatClusterOfAClosedWallLetsNoLightThrough) {
    // A 64 x 64 wall of square-tiled surfels at x = 100, seen from the origin through a wide cut.
    std::vector<Surfel> s;
    for (int j = 0; j < 64; ++j)
        for (int k = 0; k < 64; ++k) {
            Surfel x;
            x.p = Vec3f(100.0f, float(j) - 31.5f, float(k) - 31.5f);
            x.n = Vec3f(-1, 0, 0);
            x.area = 1.0f;
            x.radius = kSurfelCover * std::sqrt(1.0f / kPi);
            x.L_front = RGB(1.0f);
            s.push_back(x);
        }
    std::vector<Lvoxel> none;
    PointOctree tree;
    tree.build(s, none, 2);
    PCG32 rng(3, 4);
    double sum_T = 0.0, sum_L = 0.0;
    RayCounters counters;
    CloudQuery q;
    q.cut_solid_angle = 0.05f;
    const int rays = 400;
    for (int i = 0; i < rays; ++i) {
        Vec3f d = normalize(Vec3f(100.0f, (rng.next_float() - 0.5f) * 50.0f, (rng.next_float() - 0.5f) * 50.0f));
        CloudResult r = tree.trace(Ray{Vec3f(0.0f), d}, q, counters);
        sum_T += r.hit_surface ? 0.0 : r.T.x;
        sum_L += r.L().x;
    }
    EXPECT_GT(counters.cloud_cluster_hits, 0u);
    EXPECT_LT(sum_T / rays, 0.02);
    EXPECT_NEAR(sum_L / rays, 1.0, 0.02);
}

// The four-wide child test is the scalar slab test lane for lane, bit for bit: on boxes and rays that
// hit the NaN rule (an origin on a slab plane with a zero direction, +0 and -0), flat boxes, infinite
// inverse directions, every child count and a clipped tmax.
TEST(PointOctree, TheFourWideChildTestIsTheScalarSlabTest) {
    uint64_t state = 12345;
    auto uniform = [&] {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return float(state >> 40) / float(1 << 24);
    };
    const float grid[] = {-1.0f, 0.0f, 0.5f, 1.0f, 2.0f};  // box corners and origins fall on these planes
    auto pick = [&] { return grid[int(uniform() * 5) % 5]; };
    const float dirs[] = {0.0f, -0.0f, 1.0f, -1.0f, 0.3f, -2.5f};
    int hits_seen = 0, misses_seen = 0;
    for (int trial = 0; trial < 4000; ++trial) {
        ChildBoxes blocks[2] = {};
        Bounds3f boxes[8];
        const uint32_t count = 1 + uint32_t(trial % 8);
        for (uint32_t c = 0; c < count; ++c) {
            for (int a = 0; a < 3; ++a) {
                float x = uniform() < 0.5f ? pick() : 3.0f * uniform() - 1.0f;
                float w = uniform() < 0.2f ? 0.0f : 3.0f * uniform();  // some flat boxes
                boxes[c].lo[a] = blocks[c / 4].lo[a][c % 4] = x;
                boxes[c].hi[a] = blocks[c / 4].hi[a][c % 4] = x + w;
            }
        }
        Vec3f o, d;
        for (int a = 0; a < 3; ++a) {
            o[a] = uniform() < 0.5f ? pick() : 4.0f * uniform() - 2.0f;
            d[a] = uniform() < 0.5f ? dirs[int(uniform() * 6) % 6] : 2.0f * uniform() - 1.0f;
        }
        if (d.x == 0.0f && d.y == 0.0f && d.z == 0.0f) d.x = 1.0f;
        const Vec3f inv_d = safe_inverse(d);
        const float tmax = uniform() < 0.3f ? 0.7f : kInfinity;
        for (uint32_t k = 0; k < count; k += 4) {
            float t0[4], t1[4];
            const int hits = intersect_four_children(blocks[k / 4], std::min<uint32_t>(4, count - k), o, inv_d, tmax, t0, t1);
            for (uint32_t l = 0; l < 4; ++l) {
                float s0 = 0.0f, s1 = 0.0f;
                const bool scalar = k + l < count && boxes[k + l].intersect(o, inv_d, 0.0f, tmax, s0, s1);
                ASSERT_EQ(bool(hits & (1 << l)), scalar) << "trial " << trial << " child " << k + l;
                if (!scalar) {
                    misses_seen += k + l < count;
                    continue;
                }
                ++hits_seen;
                EXPECT_EQ(std::signbit(t0[l]), std::signbit(s0));
                EXPECT_EQ(t0[l], s0);
                EXPECT_EQ(t1[l], s1);
            }
        }
    }
    EXPECT_GT(hits_seen, 500);  // both outcomes are exercised
    EXPECT_GT(misses_seen, 1000);
}
