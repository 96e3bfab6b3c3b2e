// Majorant-grid DDA: the pieces tile the ray's overlap with the grid, in order, and each piece
// lies inside the block whose bound it reports.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "lvox/majorant_grid.h"
#include "lvox/rng.h"

using namespace lvox;

namespace {

// A constant grid: sigma_t = 1 everywhere.
struct BlockGrid {
    static constexpr int n = 24, B = 8;
    VoxelGrid grid;
    TransferFunction tf;
    MajorantGrid maj;
    BlockGrid()
        : grid(make()), tf({{0.0f, 0.0f}, {1000.0f, 1.0f}}, {{0.0f, RGB(1.0f)}}, 1000.0f), maj(grid, tf, B) {}
    static VoxelGrid make() {
        std::vector<float> v(n * n * n);
        std::fill(v.begin(), v.end(), 1.0f);  // HU 1 -> opacity 0.001 -> sigma_t 1
        return VoxelGrid::from_floats(v, n, n, n);
    }
};

}  // namespace

TEST(MajorantDDA, PiecesTileTheOverlap) {
    BlockGrid g;
    PCG32 rng(7, 3);
    for (int trial = 0; trial < 2000; ++trial) {
        Vec3f o(rng.next_float() * 60 - 18, rng.next_float() * 60 - 18, rng.next_float() * 60 - 18);
        Vec3f d = normalize(Vec3f(rng.next_float() - 0.5f, rng.next_float() - 0.5f, rng.next_float() - 0.5f));
        if (trial % 10 == 0) d = Vec3f(trial % 20 == 0 ? 1.0f : 0.0f, trial % 20 == 0 ? 0.0f : -1.0f, 0.0f);
        Ray ray{o, d};
        float t0, t1;
        bool hits = g.grid.voxel_bounds().intersect(o, safe_inverse(d), 0.0f, 1e30f, t0, t1);
        float expected_start = hits ? t0 : 0.0f, expected_end = hits ? t1 : 0.0f;
        float prev_end = -1.0f;
        float covered = 0.0f;
        int pieces = 0;
        g.maj.traverse(ray, 0.0f, 1e30f, [&](float a, float b, float sigma) {
            EXPECT_LT(a, b);
            if (pieces == 0) EXPECT_NEAR(a, expected_start, 1e-3f);
            else EXPECT_NEAR(a, prev_end, 1e-3f);
            // The piece's midpoint lies inside the grid (with float slack), and the bound covers
            // the constant sigma_t = 1 of this grid.
            Vec3f mid = ray.at(0.5f * (a + b));
            Bounds3f slack = g.grid.voxel_bounds();
            slack.lo = slack.lo - Vec3f(1e-3f);
            slack.hi = slack.hi + Vec3f(1e-3f);
            EXPECT_TRUE(slack.contains(mid));
            EXPECT_GE(sigma, 1.0f - 1e-4f);
            prev_end = b;
            covered += b - a;
            ++pieces;
            return true;
        });
        if (hits && t1 > t0) {
            EXPECT_GT(pieces, 0);
            EXPECT_NEAR(covered, expected_end - expected_start, 1e-3f);
            EXPECT_LE(pieces, 3 * 3 + 3);  // at most one piece per block crossed (3 per axis)
        } else {
            EXPECT_EQ(pieces, 0);
        }
    }
}

TEST(MajorantDDA, AxisAlignedRayVisitsBlocksInOrder) {
    // HU rises with the block index along x so sigma_maj identifies the block.
    const int n = 32, B = 8;
    std::vector<float> v(n * n * n);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) v[(k * n + j) * n + i] = float((i / B) * 100 + 50);
    VoxelGrid grid = VoxelGrid::from_floats(v, n, n, n);
    TransferFunction tf({{0.0f, 0.0f}, {1000.0f, 1.0f}}, {{0.0f, RGB(1.0f)}}, 1.0f);
    MajorantGrid maj(grid, tf, B);
    std::vector<std::pair<float, float>> pieces;
    std::vector<float> sigmas;
    maj.traverse(Ray{{-10.0f, 15.5f, 15.5f}, {1.0f, 0.0f, 0.0f}}, 0.0f, 1e30f, [&](float a, float b, float s) {
        pieces.push_back({a, b});
        sigmas.push_back(s);
        return true;
    });
    ASSERT_EQ(pieces.size(), 4u);
    for (int b = 0; b < 4; ++b) {
        EXPECT_NEAR(pieces[b].first, 10.0f + b * B - 0.5f + (b == 0 ? 0.0f : 0.0f), 1e-4f);
        // Block b holds HU 100b+50; its border voxels reach into blocks b-1 and b+1.
        float hi = float(std::min(b + 1, 3) * 100 + 50) / 1000.0f;
        EXPECT_NEAR(sigmas[b], hi, 1e-3f);
    }
    EXPECT_NEAR(pieces.back().second, 10.0f + n - 0.5f, 1e-4f);
}

TEST(MajorantDDA, EarlyStopAndMiss) {
    BlockGrid g;
    int calls = 0;
    g.maj.traverse(Ray{{-5.0f, 1.0f, 1.0f}, {1.0f, 0.0f, 0.0f}}, 0.0f, 1e30f, [&](float, float, float) {
        ++calls;
        return false;
    });
    EXPECT_EQ(calls, 1);
    calls = 0;
    g.maj.traverse(Ray{{-5.0f, 100.0f, 1.0f}, {1.0f, 0.0f, 0.0f}}, 0.0f, 1e30f, [&](float, float, float) {
        ++calls;
        return true;
    });
    EXPECT_EQ(calls, 0);
}
