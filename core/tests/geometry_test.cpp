// Ray/box slab test and ray/triangle intersection against hand-computed cases.
#include <gtest/gtest.h>

#include "lvox/bvh.h"
#include "lvox/rng.h"

using namespace lvox;

TEST(RayBox, HitsAndMisses) {
    Bounds3f b;
    b.expand({0, 0, 0});
    b.expand({1, 2, 3});
    float t0, t1;
    Vec3f d(1, 0, 0);
    ASSERT_TRUE(b.intersect({-1, 1, 1}, safe_inverse(d), 0.0f, 100.0f, t0, t1));
    EXPECT_FLOAT_EQ(t0, 1.0f);
    EXPECT_FLOAT_EQ(t1, 2.0f);
    EXPECT_FALSE(b.intersect({-1, 5, 1}, safe_inverse(d), 0.0f, 100.0f, t0, t1));
    // Origin inside: entry clamps to tmin.
    ASSERT_TRUE(b.intersect({0.5f, 1, 1}, safe_inverse(d), 0.0f, 100.0f, t0, t1));
    EXPECT_FLOAT_EQ(t0, 0.0f);
    EXPECT_FLOAT_EQ(t1, 0.5f);
    // tmax before the box.
    EXPECT_FALSE(b.intersect({-1, 1, 1}, safe_inverse(d), 0.0f, 0.5f, t0, t1));
    // Diagonal ray.
    Vec3f dd = normalize(Vec3f(1, 2, 3));
    ASSERT_TRUE(b.intersect({0, 0, 0}, safe_inverse(dd), 0.0f, 100.0f, t0, t1));
    EXPECT_NEAR(t1, length(Vec3f(1, 2, 3)), 1e-5f);
}

TEST(RayBox, AxisParallelOnSlabPlaneDoesNotProduceNaN) {
    Bounds3f b;
    b.expand({0, 0, 0});
    b.expand({1, 1, 1});
    float t0 = -7, t1 = -7;
    // Origin exactly on the y = 0 plane, travelling parallel to it.
    bool hit = b.intersect({-1, 0, 0.5f}, safe_inverse(Vec3f(1, 0, 0)), 0.0f, 100.0f, t0, t1);
    if (hit) {
        EXPECT_FALSE(std::isnan(t0));
        EXPECT_FALSE(std::isnan(t1));
    }
}

TEST(Triangle, HitBarycentricsAndBackface) {
    Vec3f v0(0, 0, 0), v1(1, 0, 0), v2(0, 1, 0);
    float t, b1, b2;
    Ray r{{0.25f, 0.25f, 1.0f}, {0, 0, -1}};
    ASSERT_TRUE(intersect_triangle(r, v0, v1 - v0, v2 - v0, 0.0f, 10.0f, t, b1, b2));
    EXPECT_FLOAT_EQ(t, 1.0f);
    EXPECT_FLOAT_EQ(b1, 0.25f);
    EXPECT_FLOAT_EQ(b2, 0.25f);
    Ray back{{0.25f, 0.25f, -1.0f}, {0, 0, 1}};  // two-sided: hits from behind as well
    EXPECT_TRUE(intersect_triangle(back, v0, v1 - v0, v2 - v0, 0.0f, 10.0f, t, b1, b2));
    Ray miss{{0.75f, 0.75f, 1.0f}, {0, 0, -1}};
    EXPECT_FALSE(intersect_triangle(miss, v0, v1 - v0, v2 - v0, 0.0f, 10.0f, t, b1, b2));
    // Degenerate triangle never hits.
    EXPECT_FALSE(intersect_triangle(r, v0, v1 - v0, (v1 - v0) * 2.0f, 0.0f, 10.0f, t, b1, b2));
}

TEST(BVH, MatchesBruteForceOnRandomSoup) {
    PCG32 rng(11, 5);
    TriangleSoup soup;
    for (int i = 0; i < 3000; ++i) {
        Vec3f c(rng.next_float() * 10, rng.next_float() * 10, rng.next_float() * 10);
        auto jitter = [&] { return Vec3f(rng.next_float() - 0.5f, rng.next_float() - 0.5f, rng.next_float() - 0.5f); };
        soup.add(c + jitter(), c + jitter(), c + jitter(), uint32_t(i));
    }
    BVH bvh;
    bvh.build(soup);
    int hits = 0;
    for (int i = 0; i < 2000; ++i) {
        Vec3f o(rng.next_float() * 14 - 2, rng.next_float() * 14 - 2, rng.next_float() * 14 - 2);
        Vec3f d = normalize(Vec3f(rng.next_float() - 0.5f, rng.next_float() - 0.5f, rng.next_float() - 0.5f));
        TriangleHit a = bvh.intersect(soup, {o, d}, 0.0f, kInfinity);
        TriangleHit b = BVH::intersect_brute_force(soup, {o, d}, 0.0f, kInfinity);
        ASSERT_EQ(a.valid(), b.valid());
        if (a.valid()) {
            ++hits;
            EXPECT_FLOAT_EQ(a.t, b.t);
            EXPECT_EQ(bvh.occluded(soup, {o, d}, 0.0f, kInfinity), true);
        }
    }
    EXPECT_GT(hits, 200);
}
