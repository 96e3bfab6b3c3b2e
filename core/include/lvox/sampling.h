// Sampling routines: directions on the hemisphere and sphere, the Henyey-Greenstein phase function.
#pragma once

#include <algorithm>
#include <cmath>

#include "lvox/vecmath.h"

namespace lvox {

// Cosine-weighted direction around the unit normal n; pdf = cos(theta) / pi.
inline Vec3f sample_cosine_hemisphere(const Vec3f &n, float u1, float u2) {
    // Concentric-free variant: r = sqrt(u1) keeps the mapping simple and stratification-friendly.
    float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
    float x = r * std::cos(phi), y = r * std::sin(phi), z = std::sqrt(std::max(0.0f, 1.0f - u1));
    Vec3f t, b;
    coordinate_system(n, t, b);
    return t * x + b * y + n * z;
}

// Samples the Henyey-Greenstein phase function around the propagation direction `forward`
// (the direction the light travels before scattering); returns the new propagation direction.
// Its pdf equals phase_hg(dot(forward, result), g).
inline Vec3f sample_hg(const Vec3f &forward, float g, float u1, float u2) {
    float cos_theta;
    if (std::fabs(g) < 1e-3f) {
        cos_theta = 1.0f - 2.0f * u1;
    } else {
        float s = (1.0f - g * g) / (1.0f - g + 2.0f * g * u1);
        cos_theta = (1.0f + g * g - s * s) / (2.0f * g);
    }
    cos_theta = std::clamp(cos_theta, -1.0f, 1.0f);
    float sin_theta = std::sqrt(std::max(0.0f, 1.0f - cos_theta * cos_theta));
    float phi = 2.0f * kPi * u2;
    Vec3f t, b;
    coordinate_system(forward, t, b);
    return t * (sin_theta * std::cos(phi)) + b * (sin_theta * std::sin(phi)) + forward * cos_theta;
}

// A point s in [0, dt] of a ray-marching step, drawn in proportion to the transmittance inside the
// step for the channel-mean sigma_t, and the per-channel weight T sigma_t e^{-sigma_t s} / pdf(s):
// lighting the step at s is then exact for a step of constant sigma_t whatever the light does across it.
struct StepPoint {
    float s;
    RGB weight;
};
inline StepPoint sample_step_point(const RGB &T, const RGB &sigma_t, float dt, float u) {
    float sigma_bar = (sigma_t.x + sigma_t.y + sigma_t.z) / 3.0f;
    float e_bar = -std::expm1(-sigma_bar * dt);
    float s = std::clamp(-std::log1p(-u * e_bar) / sigma_bar, 0.0f, dt);
    float pdf_s = sigma_bar * std::exp(-sigma_bar * s) / e_bar;
    return {s, T * sigma_t * exp(-sigma_t * s) * (1.0f / pdf_s)};
}

// Power heuristic (beta = 2) of Veach for two strategies with one sample each.
inline float power_heuristic(float pdf_a, float pdf_b) {
    float a = pdf_a * pdf_a, b = pdf_b * pdf_b;
    return a + b > 0.0f ? a / (a + b) : 0.0f;
}

}  // namespace lvox
