#include "lvox/lights.h"

#include <algorithm>

namespace lvox {

LightSample sample_delta_light(const DeltaLight &light, const Vec3f &p, float scene_radius) {
    LightSample s;
    s.delta = true;
    s.pdf = 1.0f;
    if (light.type == DeltaLightType::Directional) {
        s.wi = -light.direction;
        s.dist = 4.0f * scene_radius;  // far enough to leave the scene
        s.L = light.intensity;
        return s;
    }
    Vec3f to_light = light.position - p;
    float d2 = dot(to_light, to_light);
    if (!(d2 > 0.0f)) return s;
    s.dist = std::sqrt(d2);
    s.wi = to_light / s.dist;
    float falloff = 1.0f;
    if (light.type == DeltaLightType::Spot) {
        float cos_theta = dot(-s.wi, light.direction);
        if (cos_theta <= light.cos_cone) return s;
        if (cos_theta < light.cos_falloff) {
            // Smoothstep between the cone edge and the start of the falloff (as pbrt-v4).
            float x = (cos_theta - light.cos_cone) / (light.cos_falloff - light.cos_cone);
            falloff = x * x * (3.0f - 2.0f * x);
        }
    }
    s.L = light.intensity * (falloff / d2);
    return s;
}

void AreaLights::build(const TriangleSoup &soup, const std::vector<Material> &materials) {
    prims_.clear();
    cdf_.clear();
    prim_pdf_.assign(soup.size(), 0.0f);
    total_power_ = 0.0f;
    std::vector<float> power;
    for (size_t i = 0; i < soup.size(); ++i) {
        const Material &m = materials[soup.material[i]];
        float lum = luminance(m.emission);
        if (max_component(m.emission) > 0.0f) {
            prims_.push_back(uint32_t(i));
            // Emitted power of a one-sided Lambertian emitter: pi * L * area (luminance as weight).
            power.push_back(std::max(lum, 1e-6f * max_component(m.emission)) * soup.area(i) * kPi);
        }
    }
    double acc = 0.0;
    for (float w : power) { acc += w; cdf_.push_back(acc); }
    total_power_ = float(acc);
    for (double &c : cdf_) c /= acc;
    if (!cdf_.empty()) cdf_.back() = 1.0;
    // The pdf is the same double difference of the CDF that sample() inverts.
    for (size_t k = 0; k < prims_.size(); ++k)
        prim_pdf_[prims_[k]] = float(cdf_[k] - (k > 0 ? cdf_[k - 1] : 0.0));
}

LightSample AreaLights::sample(const TriangleSoup &soup, const std::vector<Material> &materials, const Vec3f &p,
                               double u0, float u1, float u2) const {
    LightSample s;
    if (prims_.empty()) return s;
    size_t k = size_t(std::upper_bound(cdf_.begin(), cdf_.end(), u0) - cdf_.begin());
    k = std::min(k, prims_.size() - 1);
    uint32_t prim = prims_[k];
    // Uniform point on the triangle (square-root parametrisation).
    float su = std::sqrt(u1);
    float b1 = 1.0f - su, b2 = u2 * su;
    Vec3f q = soup.v0[prim] + soup.e1[prim] * b1 + soup.e2[prim] * b2;
    Vec3f n = cross(soup.e1[prim], soup.e2[prim]);
    float area2 = length(n);
    n = n / area2;
    Vec3f to_light = q - p;
    float d2 = dot(to_light, to_light);
    if (!(d2 > 0.0f)) return s;
    s.dist = std::sqrt(d2);
    s.wi = to_light / s.dist;
    float cos_light = -dot(n, s.wi);
    if (cos_light <= 0.0f) return s;  // back side: one-sided emitters
    float pdf_area = prim_pdf_[prim] / (0.5f * area2);
    s.pdf = pdf_area * d2 / cos_light;
    s.L = materials[soup.material[prim]].emission;
    return s;
}

float AreaLights::pdf(const TriangleSoup &soup, uint32_t prim, const Vec3f &p, const Vec3f &q) const {
    if (prim >= prim_pdf_.size() || prim_pdf_[prim] == 0.0f) return 0.0f;
    Vec3f n = cross(soup.e1[prim], soup.e2[prim]);
    float area2 = length(n);
    n = n / area2;
    Vec3f d = q - p;
    float d2 = dot(d, d);
    float cos_light = -dot(n, d) / std::sqrt(d2);
    if (cos_light <= 0.0f) return 0.0f;
    return prim_pdf_[prim] / (0.5f * area2) * d2 / cos_light;
}

}  // namespace lvox
