// The film's footprint rule for lvoxels (LvoxelFootprint): the edge allowed over a box is the slope
// times the nearest the camera comes to it while orbiting its look-at point, 0 where it may touch it.
#include <gtest/gtest.h>

#include <cmath>

#include <memory>
#include <vector>

#include "lvox/lights.h"
#include "lvox/medium.h"
#include "lvox/pointcloud/lvoxel.h"
#include "lvox/scene.h"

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

// A 32-voxel cube of uniform medium about the origin, the look-at point at one of its faces: the footprint
// allows coarse cells about the pivot and forces splits toward the far face, where the orbit passes close.
namespace {
struct ForcedSplitScene {
    Scene scene;
    LvoxelSettings st;
    ForcedSplitScene() {
        constexpr int n = 32;
        std::vector<float> values(size_t(n) * n * n, 1000.0f);
        TransferFunction tf({{0.0f, 0.0f}, {1000.0f, 0.02f}}, {{0.0f, RGB(0.8f)}}, 1.0f, 512);
        Transform world;
        world.m[3] = world.m[7] = world.m[11] = -15.5;
        scene.add_medium(std::make_shared<GridMedium>(VoxelGrid::from_floats(values, n, n, n), tf, world));
        DeltaLight light;
        light.position = Vec3f(0.0f, 100.0f, 0.0f);
        light.intensity = RGB(1e4f);
        scene.add_delta_light(light);
        scene.set_camera(PinholeCamera(Vec3f(0.0f, 0.0f, -56.0f), Vec3f(0.0f, 0.0f, -16.0f), Vec3f(0, 1, 0), 30.0f));
        scene.build();
        st.size = 1.0f;
        st.footprint = lvoxel_footprint(scene, 24, 8.0f);
    }
};
}  // namespace

TEST(LvoxelCells, TheFootprintSplitsCellsAndEachGroupCellIsWhereTheRenderFindsIt) {
    ForcedSplitScene s;
    ASSERT_GE(s.st.footprint.top_edge, 4.0f);  // the pivot's neighbourhood allows cells of several voxels
    PreprocessContext ctx;
    ctx.width = 32;
    ctx.height = 24;
    ctx.seed = 7;
    std::vector<uint32_t> group;
    std::vector<LvoxelOrigin> origins;
    std::vector<Lvoxel> lvoxels = sample_lvoxels(s.scene, s.st, DirectSettings{}, ctx, nullptr, &group, &origins);
    ASSERT_EQ(group.size(), lvoxels.size());
    const LvoxelCells cells(s.scene, s.st);
    float coarsest = 0.0f, finest = kInfinity;
    for (size_t i = 0; i < lvoxels.size(); ++i) {
        const float edge = cells.group_edge_at(lvoxels[i].center);
        coarsest = std::max(coarsest, edge);
        finest = std::min(finest, edge);
        // A uniform thin medium: each group cell is one lvoxel of its size, its own gather.
        EXPECT_FLOAT_EQ(2.0f * lvoxels[i].half, edge) << i;
        EXPECT_EQ(group[i], uint32_t(i));
    }
    EXPECT_GE(coarsest, 4.0f * finest);  // the footprint split some cells once, some twice, some not
    EXPECT_FLOAT_EQ(coarsest, cells.edge());
    // The origins replay the forced splits: a recolour finds every box.
    std::vector<Lvoxel> recoloured = lvoxels;
    EXPECT_TRUE(recolour_lvoxels(s.scene, s.st, ctx, origins, recoloured));
}
