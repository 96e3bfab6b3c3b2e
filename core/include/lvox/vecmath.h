// Small fixed-size vector and matrix types used throughout the core.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

namespace lvox {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInvPi = 1.0f / kPi;
constexpr float kInv4Pi = 1.0f / (4.0f * kPi);
constexpr float kInfinity = std::numeric_limits<float>::infinity();

struct Vec3f {
    float x = 0, y = 0, z = 0;
    constexpr Vec3f() = default;
    constexpr Vec3f(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
    constexpr explicit Vec3f(float s) : x(s), y(s), z(s) {}
    float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    float &operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    Vec3f operator+(const Vec3f &o) const { return {x + o.x, y + o.y, z + o.z}; }
    Vec3f operator-(const Vec3f &o) const { return {x - o.x, y - o.y, z - o.z}; }
    Vec3f operator*(const Vec3f &o) const { return {x * o.x, y * o.y, z * o.z}; }
    Vec3f operator/(const Vec3f &o) const { return {x / o.x, y / o.y, z / o.z}; }
    Vec3f operator*(float s) const { return {x * s, y * s, z * s}; }
    Vec3f operator/(float s) const { float r = 1.0f / s; return {x * r, y * r, z * r}; }
    Vec3f operator-() const { return {-x, -y, -z}; }
    Vec3f &operator+=(const Vec3f &o) { x += o.x; y += o.y; z += o.z; return *this; }
    Vec3f &operator*=(const Vec3f &o) { x *= o.x; y *= o.y; z *= o.z; return *this; }
    Vec3f &operator*=(float s) { x *= s; y *= s; z *= s; return *this; }
};

inline Vec3f operator*(float s, const Vec3f &v) { return v * s; }
inline float dot(const Vec3f &a, const Vec3f &b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3f cross(const Vec3f &a, const Vec3f &b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float length(const Vec3f &v) { return std::sqrt(dot(v, v)); }
inline Vec3f normalize(const Vec3f &v) { return v / length(v); }
inline Vec3f min(const Vec3f &a, const Vec3f &b) {
    return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
inline Vec3f max(const Vec3f &a, const Vec3f &b) {
    return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}
inline float max_component(const Vec3f &v) { return std::max(v.x, std::max(v.y, v.z)); }
inline float min_component(const Vec3f &v) { return std::min(v.x, std::min(v.y, v.z)); }
inline Vec3f exp(const Vec3f &v) { return {std::exp(v.x), std::exp(v.y), std::exp(v.z)}; }
inline bool is_finite(const Vec3f &v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// Linear Rec.709 RGB; a separate name from Vec3f only for readability of signatures.
using RGB = Vec3f;

inline float luminance(const RGB &c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }
inline float average(const RGB &c) { return (c.x + c.y + c.z) * (1.0f / 3.0f); }

// Builds an orthonormal basis around a unit vector n (Duff et al. 2017).
inline void coordinate_system(const Vec3f &n, Vec3f &t, Vec3f &b) {
    float sign = std::copysign(1.0f, n.z);
    float a = -1.0f / (sign + n.z);
    float bb = n.x * n.y * a;
    t = Vec3f(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
    b = Vec3f(bb, sign + n.y * n.y * a, -n.y);
}

// Row-major 4x4 affine transform in double precision (composition happens once per scene).
struct Transform {
    std::array<double, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

    Vec3f apply_point(const Vec3f &p) const {
        return {float(m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3]),
                float(m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7]),
                float(m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11])};
    }
    Vec3f apply_vector(const Vec3f &v) const {
        return {float(m[0] * v.x + m[1] * v.y + m[2] * v.z),
                float(m[4] * v.x + m[5] * v.y + m[6] * v.z),
                float(m[8] * v.x + m[9] * v.y + m[10] * v.z)};
    }
    bool is_affine() const { return m[12] == 0 && m[13] == 0 && m[14] == 0 && m[15] == 1; }
    double determinant3() const {
        return m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
               m[2] * (m[4] * m[9] - m[5] * m[8]);
    }
    // Inverse of an affine transform; the caller checks determinant3() != 0 first.
    Transform inverse_affine() const;
};

}  // namespace lvox
