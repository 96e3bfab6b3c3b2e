// A medium re-classified by another transfer function (GridMedium::with_transfer_function, the
// app's transfer-function edit): it samples exactly as a medium built afresh with that function,
// shares the majorant grid only when the extinction is unchanged, and hashes as the fresh one does
// (the point-cloud cache keys on that hash).
#include <gtest/gtest.h>

#include <vector>

#include "lvox/medium.h"

using namespace lvox;

namespace {
constexpr int kN = 12;

VoxelGrid ramp_grid() {
    std::vector<float> values;
    for (int k = 0; k < kN; ++k)
        for (int j = 0; j < kN; ++j)
            for (int i = 0; i < kN; ++i) values.push_back(float(100 * i + 10 * j + k % 3));
    return VoxelGrid::from_floats(std::move(values), kN, kN, kN);
}

TransferFunction tf(float opacity_hu, RGB colour) {
    return TransferFunction({{0.0f, 0.0f}, {opacity_hu, 1.0f}}, {{0.0f, colour}, {1200.0f, colour * 0.5f}}, 0.3f, 512);
}

uint64_t digest(const GridMedium &m, bool with_albedo) {
    ContentHasher h;
    m.hash(h, with_albedo);
    return h.digest();
}

void expect_same_medium(const GridMedium &a, const GridMedium &b) {
    ASSERT_EQ(a.majorant().bx(), b.majorant().bx());
    for (int k = 0; k < a.majorant().bz(); ++k)
        for (int j = 0; j < a.majorant().by(); ++j)
            for (int i = 0; i < a.majorant().bx(); ++i) {
                EXPECT_EQ(a.majorant().at(i, j, k), b.majorant().at(i, j, k));
                EXPECT_EQ(a.majorant().floor_at(i, j, k), b.majorant().floor_at(i, j, k));
            }
    for (float x : {0.3f, 4.7f, 9.1f})
        for (float y : {1.2f, 6.5f})
            for (float z : {0.0f, 5.5f, 10.9f}) {
                MediumSample sa = a.sample_voxel({x, y, z}), sb = b.sample_voxel({x, y, z});
                EXPECT_EQ(sa.sigma_t.x, sb.sigma_t.x);
                EXPECT_EQ(sa.albedo.x, sb.albedo.x);
                EXPECT_EQ(sa.albedo.z, sb.albedo.z);
            }
    EXPECT_EQ(digest(a, true), digest(b, true));
    EXPECT_EQ(digest(a, false), digest(b, false));
}
}  // namespace

TEST(MediumReuse, AColourOnlyEditSharesTheMajorantAndSamplesAsAFreshMedium) {
    GridMedium before(ramp_grid(), tf(900.0f, RGB(0.8f, 0.6f, 0.4f)), Transform(), 0.2f);
    auto recoloured = before.with_transfer_function(tf(900.0f, RGB(0.2f, 0.9f, 0.5f)));
    GridMedium fresh(ramp_grid(), tf(900.0f, RGB(0.2f, 0.9f, 0.5f)), Transform(), 0.2f);
    EXPECT_EQ(&recoloured->majorant(), &before.majorant());
    expect_same_medium(*recoloured, fresh);
    EXPECT_EQ(digest(*recoloured, false), digest(before, false));  // the extinction half is kept
    EXPECT_NE(digest(*recoloured, true), digest(before, true));
}

TEST(MediumReuse, AnOpacityEditBuildsANewMajorant) {
    GridMedium before(ramp_grid(), tf(900.0f, RGB(0.5f)), Transform(), 0.0f);
    auto denser = before.with_transfer_function(tf(300.0f, RGB(0.5f)));
    GridMedium fresh(ramp_grid(), tf(300.0f, RGB(0.5f)), Transform(), 0.0f);
    EXPECT_NE(&denser->majorant(), &before.majorant());
    EXPECT_GT(denser->majorant().at(0, 0, 0), before.majorant().at(0, 0, 0));  // the low-HU block
    expect_same_medium(*denser, fresh);
}
