// Light sources: point, spot and directional (delta) lights, and area emitters made of
// emissive triangles (quad lights and emissive meshes).
#pragma once

#include <vector>

#include "lvox/triangle.h"

namespace lvox {

enum class DeltaLightType { Point, Spot, Directional };

struct DeltaLight {
    DeltaLightType type = DeltaLightType::Point;
    Vec3f position;          // point and spot
    Vec3f direction{0, -1, 0};  // unit; the direction light travels (spot axis, directional)
    RGB intensity{1.0f};     // point/spot: radiant intensity [W/sr]; directional: irradiance [W/mm^2]
    float cos_cone = -1.0f;  // spot: cosine of the half-angle where the light ends
    float cos_falloff = -1.0f;  // spot: cosine of the half-angle where the falloff starts
};

struct LightSample {
    Vec3f wi;           // unit direction from the shading point toward the light
    float dist = 0;     // distance to the light point (large for directional lights)
    RGB L{0.0f};        // incident radiance (area) or intensity/distance^2 (delta)
    float pdf = 0;      // solid-angle pdf incl. light selection; 1 for delta lights
    bool delta = false;
};

LightSample sample_delta_light(const DeltaLight &light, const Vec3f &p, float scene_radius);

// Emissive triangles, sampled in proportion to their emitted power.
class AreaLights {
  public:
    void build(const TriangleSoup &soup, const std::vector<Material> &materials);
    bool empty() const { return prims_.empty(); }
    size_t count() const { return prims_.size(); }
    float total_power() const { return total_power_; }

    // Samples a point on an emitter as seen from p (u0, with 53 random bits, picks the triangle;
    // u1/u2 the point).
    LightSample sample(const TriangleSoup &soup, const std::vector<Material> &materials, const Vec3f &p, double u0,
                       float u1, float u2) const;
    // Solid-angle pdf of sample() for direction toward hit point q on triangle prim (for MIS).
    float pdf(const TriangleSoup &soup, uint32_t prim, const Vec3f &p, const Vec3f &q) const;

  private:
    std::vector<uint32_t> prims_;
    std::vector<double> cdf_;        // normalised, in double so millions of emitters stay exact
    std::vector<float> prim_pdf_;   // selection probability per soup triangle (0 if not emissive)
    float total_power_ = 0;
};

}  // namespace lvox
