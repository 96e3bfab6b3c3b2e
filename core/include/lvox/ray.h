// Rays and axis-aligned bounding boxes.
#pragma once

#include "lvox/vecmath.h"

namespace lvox {

struct Ray {
    Vec3f o;
    Vec3f d;  // not necessarily unit length; t is measured in units of |d|
    Vec3f at(float t) const { return o + d * t; }
};

struct Bounds3f {
    Vec3f lo{kInfinity, kInfinity, kInfinity};
    Vec3f hi{-kInfinity, -kInfinity, -kInfinity};

    bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
    void expand(const Vec3f &p) { lo = min(lo, p); hi = max(hi, p); }
    void expand(const Bounds3f &b) { lo = min(lo, b.lo); hi = max(hi, b.hi); }
    Vec3f centroid() const { return (lo + hi) * 0.5f; }
    Vec3f extent() const { return hi - lo; }
    float surface_area() const {
        if (empty()) return 0.0f;
        Vec3f e = extent();
        return 2.0f * (e.x * e.y + e.y * e.z + e.z * e.x);
    }
    int max_axis() const {
        Vec3f e = extent();
        return (e.x >= e.y && e.x >= e.z) ? 0 : (e.y >= e.z ? 1 : 2);
    }
    bool contains(const Vec3f &p) const {
        return p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
    }

    // Slab test. On a hit, [t0, t1] is the overlap of the ray with the box within [tmin, tmax].
    // inv_d may hold infinities (axis-parallel rays); NaN from 0*inf is avoided by the min/max order.
    bool intersect(const Vec3f &o, const Vec3f &inv_d, float tmin, float tmax, float &t0, float &t1) const {
        for (int a = 0; a < 3; ++a) {
            float tn = (lo[a] - o[a]) * inv_d[a];
            float tf = (hi[a] - o[a]) * inv_d[a];
            if (tn > tf) std::swap(tn, tf);
            // Written so that NaN (origin on a slab plane, direction parallel) keeps the old bound.
            tmin = tn > tmin ? tn : tmin;
            tmax = tf < tmax ? tf : tmax;
            if (tmin > tmax) return false;
        }
        t0 = tmin;
        t1 = tmax;
        return true;
    }
};

inline Vec3f safe_inverse(const Vec3f &d) {
    auto inv = [](float v) { return v != 0.0f ? 1.0f / v : std::copysign(kInfinity, v); };
    return {inv(d.x), inv(d.y), inv(d.z)};
}

}  // namespace lvox
