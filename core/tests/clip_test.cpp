// Clipping a medium: world half-spaces become voxel-space ones; the medium is empty outside and ray
// intervals are cut to the kept region.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "lvox/medium.h"

using namespace lvox;

namespace {
// A 4^3 grid of HU 0 with sigma_t 0.5 everywhere, voxels 2 x 3 x 1 mm, the grid shifted by (10, 0, 0).
GridMedium clipped_medium(const std::vector<ClipPlane> &clip) {
    auto voxels = std::make_shared<std::vector<int16_t>>(64, int16_t(0));
    VoxelGrid grid(VoxelType::Int16, voxels->data(), 4, 4, 4, voxels);
    TransferFunction tf({{-1000.0f, 1.0f}, {1000.0f, 1.0f}}, {{0.0f, RGB(0.5f)}}, 0.5f, 256);
    Transform t;
    t.m = {2, 0, 0, 10, 0, 3, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    return GridMedium(std::move(grid), std::move(tf), t, 0.0f, 8, clip);
}
}  // namespace

TEST(Clip, TheMediumIsEmptyOnTheOtherSideOfAWorldPlane) {
    GridMedium m = clipped_medium({{Vec3f(1, 0, 0), 13.0f}});  // keep world x <= 13, i.e. voxel x <= 1.5
    EXPECT_GT(m.sample_voxel(Vec3f(1.4f, 1.0f, 1.0f)).sigma_t.x, 0.0f);
    EXPECT_EQ(m.sample_voxel(Vec3f(1.6f, 1.0f, 1.0f)).sigma_t.x, 0.0f);
    EXPECT_TRUE(m.clipped());
    EXPECT_FALSE(clipped_medium({}).clipped());
}

TEST(Clip, RayIntervalsAreCutToTheKeptSlab) {
    // Keep 11 <= world x <= 13 and world y <= 6: voxel x in [0.5, 1.5], voxel y <= 2.
    GridMedium m = clipped_medium({{Vec3f(1, 0, 0), 13.0f}, {Vec3f(-2, 0, 0), -22.0f}, {Vec3f(0, 1, 0), 6.0f}});
    Ray along_x{Vec3f(-1.0f, 1.0f, 1.0f), Vec3f(1.0f, 0.0f, 0.0f)};  // voxel space, unit steps
    float t0 = 0.0f, t1 = 100.0f;
    ASSERT_TRUE(m.clip_interval(along_x, t0, t1));
    EXPECT_NEAR(t0, 1.5f, 1e-5f);
    EXPECT_NEAR(t1, 2.5f, 1e-5f);
    Ray above{Vec3f(-1.0f, 3.0f, 1.0f), Vec3f(1.0f, 0.0f, 0.0f)};  // parallel to y <= 2, outside it
    t0 = 0.0f, t1 = 100.0f;
    EXPECT_FALSE(m.clip_interval(above, t0, t1));
}

TEST(Clip, PlanesWithoutANormalOrWithNaNAreRefused) {
    EXPECT_THROW(clipped_medium({{Vec3f(0, 0, 0), 1.0f}}), std::invalid_argument);
    EXPECT_THROW(clipped_medium({{Vec3f(1, 0, 0), std::nanf("")}}), std::invalid_argument);
}

TEST(Clip, TheFloorOfSigmaTIsZeroAcrossAPlaneOrOutsideTheGrid) {
    // A homogeneous medium (sigma_t 0.5 in every channel): its floor is that value over boxes inside
    // the grid and the kept side, and 0 over any box that reaches past either.
    GridMedium whole = clipped_medium({});
    auto box = [](Vec3f lo, Vec3f hi) { return Bounds3f{lo, hi}; };
    // World x of the grid: 10 + 2 (i) for i in [-0.5, 3.5] -> [9, 17]; y [-1.5, 10.5]; z [-0.5, 3.5].
    EXPECT_NEAR(whole.sigma_t_floor(box(Vec3f(10, 0, 0), Vec3f(16, 9, 3))), 0.5f, 1e-6f);
    EXPECT_EQ(whole.sigma_t_floor(box(Vec3f(8, 0, 0), Vec3f(16, 9, 3))), 0.0f);  // past the grid's x
    GridMedium cut = clipped_medium({{Vec3f(1, 0, 0), 13.0f}});                 // keep world x <= 13
    EXPECT_NEAR(cut.sigma_t_floor(box(Vec3f(10, 0, 0), Vec3f(12.5f, 9, 3))), 0.5f, 1e-6f);
    EXPECT_EQ(cut.sigma_t_floor(box(Vec3f(10, 0, 0), Vec3f(14, 9, 3))), 0.0f);   // across the plane
}
