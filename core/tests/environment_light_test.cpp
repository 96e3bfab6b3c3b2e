// The environment light: Mitsuba's lat-long lookup, a pdf that integrates to 1 and is the density of
// sample(), an unbiased Monte Carlo estimate of the light's integral, and the constructor's checks.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

#include "lvox/environment_light.h"
#include "lvox/integrators/direct.h"
#include "lvox/rng.h"
#include "lvox/scene.h"

using namespace lvox;

namespace {

constexpr double kPiD = 3.14159265358979323846;
const std::array<float, 9> kIdentity{1, 0, 0, 0, 1, 0, 0, 0, 1};
// 90 degrees about +z: x -> y, y -> -x (row-major world_from_local).
const std::array<float, 9> kRotZ90{0, -1, 0, 1, 0, 0, 0, 0, 1};

// Mitsuba's uv_to_direction in the local frame.
Vec3f local_direction(double u, double v) {
    double phi = 2.0 * kPiD * u, theta = kPiD * v;
    return Vec3f(float(std::sin(phi) * std::sin(theta)), float(std::cos(theta)), float(-std::cos(phi) * std::sin(theta)));
}

Vec3f rotate(const std::array<float, 9> &R, const Vec3f &d) {
    return {R[0] * d.x + R[1] * d.y + R[2] * d.z, R[3] * d.x + R[4] * d.y + R[5] * d.z,
            R[6] * d.x + R[7] * d.y + R[8] * d.z};
}

// A reproducible, uneven map (values in [0.05, 2.05), channels differ).
std::vector<RGB> random_map(int w, int h, uint64_t seed) {
    PCG32 rng = pixel_rng(seed, 7);
    std::vector<RGB> t(size_t(w) * h);
    for (RGB &c : t) c = RGB(0.05f + 2.0f * rng.next_float(), 0.05f + 2.0f * rng.next_float(), 0.05f + 2.0f * rng.next_float());
    return t;
}

std::vector<RGB> one_bright_texel(int w, int h, int x, int y) {
    std::vector<RGB> t(size_t(w) * h, RGB(0.0f));
    t[size_t(y) * w + x] = RGB(1000.0f, 500.0f, 250.0f);
    return t;
}

// Midpoint quadrature over (theta, phi) of f(world direction) sin(theta), per channel.
template <class F>
std::array<double, 3> integrate_sphere(F &&f, int n_theta = 512, int n_phi = 1024) {
    std::array<double, 3> sum{0, 0, 0};
    const double dtheta = kPiD / n_theta, dphi = 2.0 * kPiD / n_phi;
    for (int i = 0; i < n_theta; ++i) {
        double theta = (i + 0.5) * dtheta, w = std::sin(theta) * dtheta * dphi;
        for (int j = 0; j < n_phi; ++j) {
            double phi = (j + 0.5) * dphi;
            Vec3f d(float(std::sin(theta) * std::cos(phi)), float(std::cos(theta)), float(std::sin(theta) * std::sin(phi)));
            RGB v = f(d);
            for (int c = 0; c < 3; ++c) sum[c] += w * v[c];
        }
    }
    return sum;
}

}  // namespace

// ---- Lookup: Mitsuba's convention, texel-centred in phi, align-corners in theta, rotated.
TEST(EnvironmentLight, TexelCentresReturnTheirTexelTimesScaleUnderARotation) {
    const int W = 8, H = 5;
    std::vector<RGB> texels = random_map(W, H, 3);
    const RGB scale(2.0f, 0.5f, 3.0f);
    EnvironmentLight env(W, H, texels, kRotZ90, scale);
    for (int y = 1; y < H - 1; ++y)  // the poles' rows meet at one point: phi is undefined there
        for (int x = 0; x < W; ++x) {
            Vec3f w = rotate(kRotZ90, local_direction((x + 0.5) / W, double(y) / (H - 1)));
            RGB expected = texels[size_t(y) * W + x] * scale;
            RGB got = env.Le(w);
            for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], expected[c], 1e-4f * expected[c]) << x << "," << y;
        }
    // Half-way between two column centres (u = (x + 1) / W): their mean; wrapping at u = 0.
    for (int x = 0; x < W; ++x) {
        Vec3f w = rotate(kRotZ90, local_direction(double(x + 1) / W, 2.0 / (H - 1)));
        RGB expected = (texels[2 * W + x] + texels[2 * W + (x + 1) % W]) * 0.5f * scale;
        RGB got = env.Le(w);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], expected[c], 1e-4f * expected[c]) << x;
    }
}

TEST(EnvironmentLight, MitsubaAxes) {
    // Row 0 is +Y, the last row -Y; local -Z is u = 0 (between the last and the first column).
    const int W = 4, H = 3;
    std::vector<RGB> t(W * H, RGB(0.0f));
    for (int x = 0; x < W; ++x) {
        t[x] = RGB(1, 0, 0);                  // top row
        t[size_t(2) * W + x] = RGB(0, 0, 1);  // bottom row
    }
    t[W + 3] = RGB(0, 4, 0);  // middle row: columns 3 and 0 meet at u = 0
    t[W + 0] = RGB(0, 2, 0);
    t[W + 1] = RGB(0, 8, 0);  // column 1 centre: u = 1.5 / 4, phi = 3pi/4
    EnvironmentLight env(W, H, t, kIdentity, RGB(1.0f));
    EXPECT_NEAR(env.Le({0, 1, 0}).x, 1.0f, 1e-6f);
    EXPECT_NEAR(env.Le({0, -1, 0}).z, 1.0f, 1e-6f);
    EXPECT_NEAR(env.Le({0, 0, -1}).y, 3.0f, 1e-5f);
    Vec3f d = normalize(Vec3f(std::sin(0.75f * kPi), 0.0f, -std::cos(0.75f * kPi)));
    EXPECT_NEAR(env.Le(d).y, 8.0f, 1e-4f);
    // A single row does not depend on theta.
    EnvironmentLight row(2, 1, {RGB(1.0f), RGB(3.0f)}, kIdentity, RGB(1.0f));
    Vec3f a = local_direction(0.25, 0.1), b = local_direction(0.25, 0.9);
    EXPECT_NEAR(row.Le(a).x, 1.0f, 1e-5f);
    EXPECT_NEAR(row.Le(b).x, 1.0f, 1e-5f);
    EXPECT_NEAR(row.Le(local_direction(0.5, 0.5)).x, 2.0f, 1e-5f);
}

// ---- The pdf: normalised, and the very density sample() draws from.
TEST(EnvironmentLight, PdfIntegratesToOne) {
    struct Case { int w, h; std::vector<RGB> texels; std::array<float, 9> R; };
    std::vector<Case> cases = {{8, 4, random_map(8, 4, 1), kIdentity},
                               {8, 4, random_map(8, 4, 2), kRotZ90},
                               {16, 8, one_bright_texel(16, 8, 5, 3), kRotZ90},
                               {16, 8, one_bright_texel(16, 8, 15, 0), kIdentity},
                               {6, 1, random_map(6, 1, 4), kIdentity},
                               {1, 1, {RGB(0.3f)}, kIdentity}};
    for (const Case &k : cases) {
        EnvironmentLight env(k.w, k.h, k.texels, k.R, RGB(1.0f));
        // The pdf jumps at its cells' edges: a midpoint rule in the light's own frame (rotated back
        // to the world) with those edges on its grid lines is exact but for rounding.
        const int n_theta = 128 * std::max(k.h - 1, 1), n_phi = 64 * k.w;
        double integral = 0.0;
        for (int i = 0; i < n_theta; ++i) {
            double v = (i + 0.5) / n_theta, w = std::sin(kPiD * v) * (kPiD / n_theta) * (2.0 * kPiD / n_phi);
            for (int j = 0; j < n_phi; ++j) integral += w * env.pdf(rotate(k.R, local_direction((j + 0.5) / n_phi, v)));
        }
        EXPECT_NEAR(integral, 1.0, 1e-4) << k.w << "x" << k.h;
        // And by a quadrature in world (theta, phi) that knows nothing of the light's frame.
        auto world = integrate_sphere([&](const Vec3f &d) { return RGB(env.pdf(d)); });
        EXPECT_NEAR(world[0], 1.0, 1e-2) << k.w << "x" << k.h;
    }
}

TEST(EnvironmentLight, SamplePdfIsPdfAndLIsLe) {
    EnvironmentLight env(16, 8, random_map(16, 8, 5), kRotZ90, RGB(1.5f));
    PCG32 rng = pixel_rng(11, 0);
    for (int i = 0; i < 20000; ++i) {
        LightSample ls = env.sample(rng.next_float(), rng.next_float(), 10.0f);
        ASSERT_GT(ls.pdf, 0.0f);
        EXPECT_NEAR(length(ls.wi), 1.0f, 1e-5f);
        EXPECT_EQ(ls.pdf, env.pdf(ls.wi));
        RGB le = env.Le(ls.wi);
        EXPECT_EQ(ls.L.x, le.x);
        EXPECT_EQ(ls.L.y, le.y);
        EXPECT_EQ(ls.L.z, le.z);
        EXPECT_FALSE(ls.delta);
        EXPECT_EQ(ls.dist, 40.0f);
    }
}

// The histogram of sample() over a grid of bins matches the integral of pdf() over each bin.
TEST(EnvironmentLight, SamplesFollowPdf) {
    for (int map = 0; map < 2; ++map) {
        EnvironmentLight env = map == 0 ? EnvironmentLight(8, 4, random_map(8, 4, 6), kIdentity, RGB(1.0f))
                                        : EnvironmentLight(16, 8, one_bright_texel(16, 8, 5, 3), kRotZ90, RGB(1.0f));
        const int nt = 12, np = 24, N = 1 << 18;
        std::vector<double> counts(nt * np, 0.0), expected(nt * np, 0.0);
        auto bin = [&](const Vec3f &d) {
            double theta = std::acos(std::clamp(double(d.y), -1.0, 1.0));
            double phi = std::atan2(double(d.z), double(d.x));
            if (phi < 0) phi += 2.0 * kPiD;
            int i = std::min(nt - 1, int(theta / kPiD * nt)), j = std::min(np - 1, int(phi / (2.0 * kPiD) * np));
            return i * np + j;
        };
        PCG32 rng = pixel_rng(12, map);
        for (int s = 0; s < N; ++s) {
            LightSample ls = env.sample(rng.next_float(), rng.next_float(), 1.0f);
            counts[bin(ls.wi)] += 1.0;
        }
        const int qt = 100, qp = 100;  // quadrature points per bin
        for (int b = 0; b < nt * np; ++b) {
            int i = b / np, j = b % np;
            double sum = 0.0;
            for (int a = 0; a < qt; ++a)
                for (int c = 0; c < qp; ++c) {
                    double theta = (i + (a + 0.5) / qt) * kPiD / nt, phi = (j + (c + 0.5) / qp) * 2.0 * kPiD / np;
                    Vec3f d(float(std::sin(theta) * std::cos(phi)), float(std::cos(theta)), float(std::sin(theta) * std::sin(phi)));
                    sum += env.pdf(d) * std::sin(theta) * (kPiD / nt / qt) * (2.0 * kPiD / np / qp);
                }
            expected[b] = sum * N;
        }
        for (int b = 0; b < nt * np; ++b) {
            // 5 sigma of the count, plus what the quadrature may miss where a cell edge cuts the bin.
            double tol = 5.0 * std::sqrt(std::max(expected[b], 1.0)) + 0.015 * expected[b];
            EXPECT_NEAR(counts[b], expected[b], tol) << "map " << map << " bin " << b;
        }
    }
}

TEST(EnvironmentLight, ConstantMapIsUniformSphereSampling) {
    for (auto [w, h] : {std::pair{1, 1}, std::pair{4, 3}, std::pair{7, 1}}) {
        EnvironmentLight env(w, h, std::vector<RGB>(size_t(w) * h, RGB(0.7f, 0.2f, 1.0f)), kRotZ90, RGB(2.0f));
        PCG32 rng = pixel_rng(13, 0);
        for (int i = 0; i < 5000; ++i) {
            LightSample ls = env.sample(rng.next_float(), rng.next_float(), 1.0f);
            EXPECT_NEAR(ls.pdf, kInv4Pi, 1e-6f);
            EXPECT_NEAR(ls.L.x, 1.4f, 1e-5f);
            Vec3f d = normalize(Vec3f(rng.next_float() - 0.5f, rng.next_float() - 0.5f, rng.next_float() - 0.5f));
            EXPECT_NEAR(env.pdf(d), kInv4Pi, 1e-6f);
        }
    }
}

// ---- Unbiased: the Monte Carlo estimate of the integral of Le matches quadrature.
TEST(EnvironmentLight, MonteCarloIntegralMatchesQuadrature) {
    struct Case { int w, h; std::vector<RGB> texels; };
    std::vector<Case> cases = {{8, 4, random_map(8, 4, 8)}, {16, 8, one_bright_texel(16, 8, 5, 3)},
                               {5, 1, random_map(5, 1, 9)}};
    for (const Case &k : cases) {
        const RGB scale(1.0f, 2.0f, 0.5f);
        EnvironmentLight env(k.w, k.h, k.texels, kRotZ90, scale);
        auto exact = integrate_sphere([&](const Vec3f &d) { return env.Le(d); }, 1024, 2048);
        const int N = 1 << 16;
        double sum[3] = {0, 0, 0}, sum2[3] = {0, 0, 0};
        PCG32 rng = pixel_rng(14, k.w);
        for (int s = 0; s < N; ++s) {
            LightSample ls = env.sample(rng.next_float(), rng.next_float(), 1.0f);
            if (!(ls.pdf > 0.0f)) continue;
            for (int c = 0; c < 3; ++c) {
                double v = double(ls.L[c]) / ls.pdf;
                sum[c] += v;
                sum2[c] += v * v;
            }
        }
        for (int c = 0; c < 3; ++c) {
            double mean = sum[c] / N, var = std::max(0.0, sum2[c] / N - mean * mean);
            double se = std::sqrt(var / N);
            double z = (mean - exact[c]) / std::max(se, 1e-6 * std::fabs(exact[c]));
            EXPECT_LT(std::fabs(z), 4.0) << k.w << "x" << k.h << " channel " << c << ": mc " << mean << " +- " << se
                                         << ", quadrature " << exact[c];
        }
    }
}

// ---- Black maps are empty lights; bad input throws std::invalid_argument.
TEST(EnvironmentLight, BlackMapIsEmpty) {
    EnvironmentLight env(4, 2, std::vector<RGB>(8, RGB(0.0f)), kIdentity, RGB(1.0f));
    EXPECT_TRUE(env.black());
    EXPECT_EQ(env.sample(0.3f, 0.6f, 1.0f).pdf, 0.0f);
    EXPECT_EQ(env.pdf({0, 1, 0}), 0.0f);
    EnvironmentLight scaled_out(1, 1, {RGB(1.0f)}, kIdentity, RGB(0.0f));
    EXPECT_TRUE(scaled_out.black());
    EXPECT_FALSE(EnvironmentLight(1, 1, {RGB(1.0f)}, kIdentity, RGB(1.0f)).black());
}

TEST(EnvironmentLight, ConstructorRejectsBadInput) {
    const float nan = std::nanf("");
    EXPECT_THROW(EnvironmentLight(0, 1, {}, kIdentity, RGB(1.0f)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(2, 2, std::vector<RGB>(3, RGB(1.0f)), kIdentity, RGB(1.0f)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(nan, 0, 0)}, kIdentity, RGB(1.0f)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(0, -1, 0)}, kIdentity, RGB(1.0f)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(1, 0, 0)}, kIdentity, RGB(1, kInfinity, 1)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(1.0f)}, kIdentity, RGB(-1, 1, 1)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(1.0f)}, {2, 0, 0, 0, 1, 0, 0, 0, 1}, RGB(1.0f)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(1.0f)}, {1, 0, 0, 0, 1, 0, 0, 0, -1}, RGB(1.0f)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(1.0f)}, {1, 0.1f, 0, 0, 1, 0, 0, 0, 1}, RGB(1.0f)), std::invalid_argument);
    EXPECT_THROW(EnvironmentLight(1, 1, {RGB(1.0f)}, {nan, 0, 0, 0, 1, 0, 0, 0, 1}, RGB(1.0f)), std::invalid_argument);
    EXPECT_NO_THROW(EnvironmentLight(1, 1, {RGB(1.0f)}, {1, 0, 0, 0, 1, 0.0004f, 0, 0, 1}, RGB(1.0f)));
}

// ---- In a scene: what escaping rays see, the content hash, and direct light under a uniform sky.
TEST(EnvironmentLight, SceneEscapedAndHash) {
    auto env = std::make_shared<EnvironmentLight>(8, 4, random_map(8, 4, 10), kRotZ90, RGB(1.0f));
    Scene plain, lit, lit2;
    plain.set_background(RGB(0.25f));
    lit.set_background(RGB(0.25f));
    lit.set_environment(env);
    lit2.set_environment(std::make_shared<EnvironmentLight>(8, 4, random_map(8, 4, 10), kRotZ90, RGB(1.1f)));
    for (Scene *s : {&plain, &lit, &lit2}) s->build();
    Vec3f d = normalize(Vec3f(0.3f, 0.5f, -0.8f));
    EXPECT_EQ(plain.escaped(d).x, 0.25f);
    EXPECT_EQ(plain.environment(), nullptr);
    EXPECT_EQ(lit.escaped(d).y, env->Le(d).y);
    EXPECT_EQ(lit.environment(), env.get());
    EXPECT_NE(plain.content_hash(), lit.content_hash());
    EXPECT_NE(lit.content_hash(), lit2.content_hash());
    EXPECT_NE(plain.extinction_hash(), lit.extinction_hash());
}

TEST(EnvironmentLight, DirectLightUnderAUniformSkyIsOne) {
    // E / pi of a radiance-1 sky on an unoccluded surface is 1; direct_light returns exactly that estimate.
    for (auto [w, h] : {std::pair{1, 1}, std::pair{8, 4}}) {
        Scene scene;
        scene.set_environment(std::make_shared<EnvironmentLight>(w, h, std::vector<RGB>(size_t(w) * h, RGB(1.0f)),
                                                                 kIdentity, RGB(1.0f)));
        scene.build();
        DirectSettings settings;
        settings.light_samples = 4;
        DirectIntegrator direct(settings);
        RayCounters counters;
        PCG32 rng = pixel_rng(15, 0);
        const int N = 20000;
        double sum = 0, sum2 = 0;
        const Vec3f n = normalize(Vec3f(0.2f, 1.0f, -0.3f));
        for (int i = 0; i < N; ++i) {
            double v = direct.direct_light(scene, Vec3f(0.0f), n, n, true, 0.0f, rng, counters).x;
            sum += v;
            sum2 += v * v;
        }
        double mean = sum / N, se = std::sqrt(std::max(0.0, sum2 / N - mean * mean) / N);
        EXPECT_LT(std::fabs(mean - 1.0), 4.0 * se + 1e-4) << mean << " +- " << se;
        EXPECT_GT(counters.shadow_rays, 0u);
    }
}
