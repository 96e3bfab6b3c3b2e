// A triangle soup with one material index per triangle, and ray/triangle intersection.
#pragma once

#include <cstdint>
#include <vector>

#include "lvox/ray.h"

namespace lvox {

struct Material {
    RGB albedo{0.8f};   // Lambertian reflectance, two-sided
    RGB emission{0.0f}; // radiance emitted from the front side (winding normal), in W/(sr m^2) units of the scene
};

// The albedo guide a denoiser gets for a surface seen from the front (`front`) or back: an emitter's
// colour, normalized to [0, 1], where it emits toward the viewer. A light with albedo 0 would otherwise
// tell the denoiser that its bright pixels are dark material, and their light bleeds into their neighbours.
inline RGB guide_albedo(const Material &m, bool front) {
    float e = max_component(m.emission);
    return front && e > 0.0f ? m.emission * (1.0f / e) : m.albedo;
}

struct TriangleHit {
    float t = kInfinity;
    float b1 = 0, b2 = 0;   // barycentrics of vertex 1 and 2
    uint32_t prim = UINT32_MAX;
    bool valid() const { return prim != UINT32_MAX; }
};

// Triangles stored by their vertices (three Vec3f each) for cache-friendly intersection.
struct TriangleSoup {
    std::vector<Vec3f> v0, e1, e2;     // vertex 0 and the two edges from it
    std::vector<uint32_t> material;    // index into Scene materials

    size_t size() const { return v0.size(); }
    void add(const Vec3f &a, const Vec3f &b, const Vec3f &c, uint32_t mat) {
        v0.push_back(a);
        e1.push_back(b - a);
        e2.push_back(c - a);
        material.push_back(mat);
    }
    Bounds3f bounds(size_t i) const {
        Bounds3f b;
        b.expand(v0[i]);
        b.expand(v0[i] + e1[i]);
        b.expand(v0[i] + e2[i]);
        return b;
    }
    Vec3f geometric_normal(size_t i) const { return normalize(cross(e1[i], e2[i])); }
    float area(size_t i) const { return 0.5f * length(cross(e1[i], e2[i])); }
    size_t bytes() const {
        return v0.capacity() * sizeof(Vec3f) * 3 + material.capacity() * sizeof(uint32_t);
    }
};

// Moller-Trumbore, with t in (tmin, tmax). Degenerate triangles never hit.
inline bool intersect_triangle(const Ray &ray, const Vec3f &v0, const Vec3f &e1, const Vec3f &e2,
                               float tmin, float tmax, float &t, float &b1, float &b2) {
    Vec3f p = cross(ray.d, e2);
    float det = dot(e1, p);
    if (!(std::fabs(det) > 1e-20f)) return false;
    float inv_det = 1.0f / det;
    Vec3f s = ray.o - v0;
    float u = dot(s, p) * inv_det;
    if (u < 0.0f || u > 1.0f) return false;
    Vec3f q = cross(s, e1);
    float v = dot(ray.d, q) * inv_det;
    if (v < 0.0f || u + v > 1.0f) return false;
    float tt = dot(e2, q) * inv_det;
    if (!(tt > tmin && tt < tmax)) return false;
    t = tt;
    b1 = u;
    b2 = v;
    return true;
}

}  // namespace lvox
