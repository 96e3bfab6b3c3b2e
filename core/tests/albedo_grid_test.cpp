// A medium with a per-voxel albedo grid (a pre-classified or colour volume): the albedo is the grid's,
// trilinearly interpolated like the voxels; sigma_t still comes from the transfer function; the
// medium's hash changes with the grid in its albedo part only.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

#include "lvox/medium.h"

using namespace lvox;

namespace {
constexpr int kNx = 3, kNy = 2, kNz = 2;

// Albedo of voxel (i, j, k): red rises along x, green along y, blue along z.
RGB voxel_albedo(int i, int j, int k) { return {0.1f + 0.4f * i, 0.2f + 0.5f * j, 0.9f - 0.6f * k}; }

AlbedoGrid make_albedo(float scale = 1.0f) {
    std::vector<float> v;
    for (int k = 0; k < kNz; ++k)
        for (int j = 0; j < kNy; ++j)
            for (int i = 0; i < kNx; ++i) {
                RGB a = voxel_albedo(i, j, k) * scale;
                v.insert(v.end(), {a.x, a.y, a.z});
            }
    return AlbedoGrid::from_floats(std::move(v), kNx, kNy, kNz);
}

// sigma_t = the voxel value (an identity ramp from 0 to 4 1/mm), voxel value i + 2 j.
GridMedium make_medium(AlbedoGrid albedo, RGB tf_colour = RGB(0.5f)) {
    std::vector<float> values;
    for (int k = 0; k < kNz; ++k)
        for (int j = 0; j < kNy; ++j)
            for (int i = 0; i < kNx; ++i) values.push_back(float(i + 2 * j));
    VoxelGrid grid = VoxelGrid::from_floats(std::move(values), kNx, kNy, kNz);
    TransferFunction tf({{0.0f, 0.0f}, {4.0f, 1.0f}}, {{0.0f, tf_colour}}, 4.0f, 4096);
    return GridMedium(std::move(grid), std::move(tf), Transform(), 0.0f, 8, {}, std::move(albedo));
}

uint64_t medium_hash(const GridMedium &m, bool with_albedo) {
    ContentHasher h;
    m.hash(h, with_albedo);
    return h.digest();
}

void expect_rgb_near(const RGB &a, const RGB &b, float tol = 1e-5f) {
    EXPECT_NEAR(a.x, b.x, tol);
    EXPECT_NEAR(a.y, b.y, tol);
    EXPECT_NEAR(a.z, b.z, tol);
}
}  // namespace

TEST(AlbedoGrid, TheAlbedoAtVoxelCentresIsTheVoxels) {
    GridMedium m = make_medium(make_albedo());
    for (int k = 0; k < kNz; ++k)
        for (int j = 0; j < kNy; ++j)
            for (int i = 0; i < kNx; ++i) {
                MediumSample s = m.sample_voxel(Vec3f(float(i), float(j), float(k)));
                expect_rgb_near(s.albedo, voxel_albedo(i, j, k));
                // sigma_t from the transfer function on the voxel value (the table is exact on a line).
                EXPECT_NEAR(s.sigma_t.x, float(i + 2 * j), 1e-4f);
            }
}

TEST(AlbedoGrid, BetweenCentresTheAlbedoIsTrilinearAndClampedAtTheBorder) {
    GridMedium m = make_medium(make_albedo());
    // Halfway between voxels along every axis: the mean of the eight corners (linear per axis here).
    RGB mid = (voxel_albedo(0, 0, 0) + voxel_albedo(1, 1, 1)) * 0.5f;
    expect_rgb_near(m.sample_voxel(Vec3f(0.5f, 0.5f, 0.5f)).albedo, mid);
    // A quarter of the way along x from voxel (1, 0, 0).
    RGB a = voxel_albedo(1, 0, 0) * 0.75f + voxel_albedo(2, 0, 0) * 0.25f;
    expect_rgb_near(m.sample_voxel(Vec3f(1.25f, 0.0f, 0.0f)).albedo, a);
    // The half voxel at the border holds the border value (as VoxelGrid::lookup).
    expect_rgb_near(m.sample_voxel(Vec3f(-0.4f, 1.3f, 1.45f)).albedo, voxel_albedo(0, 1, 1));
    expect_rgb_near(m.albedo_grid().lookup(Vec3f(0.5f, 0.5f, 0.5f)), mid);
    // Outside the grid the medium is empty.
    MediumSample out = m.sample_voxel(Vec3f(-1.0f, 0.0f, 0.0f));
    EXPECT_EQ(out.sigma_t.x, 0.0f);
    EXPECT_EQ(out.albedo.x, 0.0f);
}

TEST(AlbedoGrid, WithoutAGridTheTransferFunctionGivesTheAlbedo) {
    GridMedium m = make_medium({});
    expect_rgb_near(m.sample_voxel(Vec3f(1.0f, 1.0f, 0.0f)).albedo, RGB(0.5f));
    EXPECT_TRUE(m.albedo_grid().empty());
}

TEST(AlbedoGrid, TheHashChangesWithTheGridInItsAlbedoPartOnly) {
    GridMedium plain = make_medium({}), coloured = make_medium(make_albedo()), dimmer = make_medium(make_albedo(0.5f));
    EXPECT_EQ(medium_hash(plain, false), medium_hash(coloured, false));
    EXPECT_EQ(medium_hash(coloured, false), medium_hash(dimmer, false));
    EXPECT_NE(medium_hash(plain, true), medium_hash(coloured, true));
    EXPECT_NE(medium_hash(coloured, true), medium_hash(dimmer, true));
    EXPECT_EQ(medium_hash(coloured, true), medium_hash(make_medium(make_albedo()), true));
    // With a grid the transfer function's albedo is unused: changing it changes nothing.
    EXPECT_EQ(medium_hash(coloured, true), medium_hash(make_medium(make_albedo(), RGB(0.9f)), true));
    EXPECT_GT(coloured.bytes(), plain.bytes());
}

TEST(AlbedoGrid, MismatchedOrOutOfRangeGridsAreRefused) {
    EXPECT_THROW(make_medium(AlbedoGrid::from_floats(std::vector<float>(2 * 2 * 2 * 3, 0.5f), 2, 2, 2)),
                 std::invalid_argument);
    std::vector<float> v(kNx * kNy * kNz * 3, 0.5f);
    v[4] = 1.5f;
    EXPECT_THROW(make_medium(AlbedoGrid::from_floats(v, kNx, kNy, kNz)), std::invalid_argument);
    v[4] = std::nanf("");
    EXPECT_THROW(make_medium(AlbedoGrid::from_floats(v, kNx, kNy, kNz)), std::invalid_argument);
    EXPECT_THROW(AlbedoGrid::from_floats(std::vector<float>(5, 0.5f), kNx, kNy, kNz), std::invalid_argument);
}
