// Transfer-function table against the exact curves, and range maxima and minima as true bounds.
#include <gtest/gtest.h>

#include <stdexcept>

#include "lvox/rng.h"
#include "lvox/transfer_function.h"

using namespace lvox;

namespace {
TransferFunction bone_like() {
    return TransferFunction({{-1000.0f, 0.0f}, {200.0f, 0.0f}, {400.0f, 0.6f}, {1500.0f, 1.0f}},
                            {{-1000.0f, RGB(0.2f, 0.1f, 0.1f)}, {300.0f, RGB(0.9f, 0.8f, 0.6f)}, {1500.0f, RGB(1.0f)}},
                            0.5f, 4096);
}
// Calls f(a, b) for 3000 random HU ranges [a, b] of up to 600 HU within [-1200, 2400].
template <class F>
void for_random_ranges(PCG32 rng, F &&f) {
    for (int i = 0; i < 3000; ++i) {
        float a = rng.next_float() * 3000 - 1200, b = a + rng.next_float() * 600;
        f(a, b);
    }
}
}  // namespace

TEST(TransferFunction, TableMatchesExact) {
    TransferFunction tf = bone_like();
    for (float hu = -1200.0f; hu <= 1800.0f; hu += 3.7f) {
        TFSample a = tf.evaluate(hu), b = tf.evaluate_exact(hu);
        EXPECT_NEAR(a.sigma_t, b.sigma_t, 2e-3f) << "hu " << hu;
        EXPECT_NEAR(a.albedo.x, b.albedo.x, 2e-3f) << "hu " << hu;
    }
    EXPECT_FLOAT_EQ(tf.evaluate_exact(400.0f).sigma_t, 0.3f);
    EXPECT_FLOAT_EQ(tf.evaluate_exact(5000.0f).sigma_t, 0.5f);   // constant beyond the last point
    EXPECT_FLOAT_EQ(tf.evaluate_exact(-3000.0f).sigma_t, 0.0f);
}

TEST(TransferFunction, RangeMaxIsAnUpperBound) {
    TransferFunction tf = bone_like();
    for_random_ranges(PCG32(3, 9), [&](float a, float b) {
        float bound = tf.max_sigma_t(a, b);
        for (int k = 0; k <= 20; ++k) EXPECT_LE(tf.evaluate(a + (b - a) * k / 20.0f).sigma_t, bound + 1e-6f);
    });
    EXPECT_FLOAT_EQ(tf.max_sigma_t(-1000.0f, 150.0f), 0.0f);  // empty range stays exactly zero
}

TEST(TransferFunction, RangeMinIsALowerBound) {
    TransferFunction tf = bone_like();
    for_random_ranges(PCG32(5, 11), [&](float a, float b) {
        float bound = tf.min_sigma_t(a, b);
        EXPECT_LE(bound, tf.max_sigma_t(a, b));
        for (int k = 0; k <= 20; ++k) EXPECT_GE(tf.evaluate(a + (b - a) * k / 20.0f).sigma_t, bound - 1e-6f);
    });
    EXPECT_FLOAT_EQ(tf.min_sigma_t(-1000.0f, 1500.0f), 0.0f);        // the range reaches the empty part
    EXPECT_NEAR(tf.min_sigma_t(1500.0f, 3000.0f), 0.5f, 2e-3f);     // flat beyond the last point (one entry below)
    EXPECT_NEAR(tf.min_sigma_t(400.0f, 1500.0f), 0.3f, 2e-3f);      // rising: the low end
}

TEST(TransferFunction, RejectsUnsortedAndOutOfRange) {
    EXPECT_THROW(TransferFunction({{0.0f, 0.1f}, {-10.0f, 0.2f}}, {{0.0f, RGB(1.0f)}}, 1.0f), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{0.0f, 1.5f}}, {{0.0f, RGB(1.0f)}}, 1.0f), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{0.0f, 0.5f}}, {{0.0f, RGB(1.2f, 0.0f, 0.0f)}}, 1.0f), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{0.0f, 0.5f}}, {{0.0f, RGB(1.0f)}}, -1.0f), std::invalid_argument);
}
