// The film's footprint rule for lvoxels (LvoxelFootprint): the edge allowed over a box is the slope
// times the nearest the camera comes to it while orbiting its look-at point, 0 where it may touch it.
#include <gtest/gtest.h>

#include <cmath>

#include "lvox/pointcloud/lvoxel.h"

using namespace lvox;

namespace {
LvoxelFootprint footprint_about_origin() {
    LvoxelFootprint fp;
    fp.pivot = Vec3f(0.0f);
    fp.radius = 100.0f;
    fp.slope = 0.01f;
    return fp;
}

Bounds3f cube(const Vec3f &center, float half) { return {center - Vec3f(half), center + Vec3f(half)}; }
}  // namespace

TEST(LvoxelFootprint, TheBoxAboutThePivotIsSeenFromTheRadiusLessItsFarthestCorner) {
    const LvoxelFootprint fp = footprint_about_origin();
    EXPECT_NEAR(fp.edge(cube(Vec3f(0.0f), 1.0f)), 0.01f * (100.0f - std::sqrt(3.0f)), 1e-5f);
    // Off to one side: its farthest point is the far corner, whatever the direction of the camera.
    EXPECT_NEAR(fp.edge(cube(Vec3f(0.0f, 0.0f, 50.0f), 1.0f)), 0.01f * (100.0f - std::sqrt(51.0f * 51.0f + 2.0f)),
                1e-5f);
    EXPECT_FLOAT_EQ(fp.edge(cube(Vec3f(0.0f, 0.0f, 50.0f), 1.0f)), fp.edge(cube(Vec3f(-50.0f, 0.0f, 0.0f), 1.0f)));
}

TEST(LvoxelFootprint, ABoxTheOrbitPassesThroughGetsNoFloorAndOneBeyondItIsSeenFromInside) {
    const LvoxelFootprint fp = footprint_about_origin();
    EXPECT_EQ(fp.edge(cube(Vec3f(0.0f, 99.0f, 0.0f), 2.0f)), 0.0f);
    // Beyond the camera's sphere: its nearest point, 150 from the pivot, is 50 beyond it.
    EXPECT_NEAR(fp.edge(cube(Vec3f(0.0f, 151.0f, 0.0f), 1.0f)), 0.01f * 50.0f, 1e-5f);
}

TEST(LvoxelFootprint, OffItAllowsAnyEdge) {
    LvoxelFootprint fp = footprint_about_origin();
    fp.slope = 0.0f;
    EXPECT_EQ(fp.edge(cube(Vec3f(0.0f), 1.0f)), 0.0f);
    EXPECT_EQ(LvoxelFootprint{}.edge(cube(Vec3f(0.0f), 1.0f)), 0.0f);
}
