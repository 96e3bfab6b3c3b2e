// The per-pixel generator: deterministic, uniform, and independent across pixels.
#include <gtest/gtest.h>

#include <cmath>

#include "lvox/rng.h"

using namespace lvox;

TEST(PCG32, SameSeedSameSequence) {
    PCG32 a = pixel_rng(42, 1234), b = pixel_rng(42, 1234), c = pixel_rng(42, 1235);
    int same_c = 0;
    for (int i = 0; i < 100; ++i) {
        uint32_t x = a.next_u32();
        EXPECT_EQ(x, b.next_u32());
        same_c += (x == c.next_u32());
    }
    EXPECT_LT(same_c, 3);
}

TEST(PCG32, FloatsInUnitIntervalWithUniformMoments) {
    PCG32 rng = pixel_rng(1, 2);
    const int n = 200000;
    double sum = 0, sum2 = 0;
    int bins[10] = {0};
    for (int i = 0; i < n; ++i) {
        float u = rng.next_float();
        ASSERT_GE(u, 0.0f);
        ASSERT_LT(u, 1.0f);
        sum += u;
        sum2 += double(u) * u;
        bins[int(u * 10)]++;
    }
    EXPECT_NEAR(sum / n, 0.5, 0.005);
    EXPECT_NEAR(sum2 / n, 1.0 / 3.0, 0.005);
    for (int b : bins) EXPECT_NEAR(b, n / 10, 5 * std::sqrt(n / 10.0));
}
