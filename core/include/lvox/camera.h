// A pinhole camera: position, look-at point, up vector and vertical field of view.
#pragma once

#include "lvox/ray.h"

namespace lvox {

class PinholeCamera {
  public:
    PinholeCamera() = default;
    // Throws std::invalid_argument for a zero view direction, up parallel to it, or fov outside (0, 180).
    PinholeCamera(const Vec3f &position, const Vec3f &look_at, const Vec3f &up, float fov_y_degrees);

    // Ray through film coordinates (x, y) in pixels, (0, 0) the top-left corner, for a width x height film.
    Ray generate_ray(float x, float y, int width, int height) const {
        float aspect = float(width) / float(height);
        float sx = (2.0f * x / float(width) - 1.0f) * tan_half_fov_ * aspect;
        float sy = (1.0f - 2.0f * y / float(height)) * tan_half_fov_;
        return {position_, normalize(forward_ + right_ * sx + up_ * sy)};
    }
    // Film coordinates (x, y) in pixels of a direction from the camera (the inverse of generate_ray);
    // false for directions at or behind the image plane.
    bool project(const Vec3f &d, int width, int height, float &x, float &y) const {
        float z = dot(d, forward_);
        if (!(z > 1e-8f)) return false;
        float aspect = float(width) / float(height);
        float sx = dot(d, right_) / z / (tan_half_fov_ * aspect), sy = dot(d, up_) / z / tan_half_fov_;
        x = 0.5f * (sx + 1.0f) * float(width);
        y = 0.5f * (1.0f - sy) * float(height);
        return true;
    }
    const Vec3f &position() const { return position_; }
    const Vec3f &look_at() const { return look_at_; }  // what an orbit turns about
    const Vec3f &forward() const { return forward_; }
    const Vec3f &up() const { return up_; }
    float tan_half_fov() const { return tan_half_fov_; }
    float fov_y_degrees() const { return 2.0f * std::atan(tan_half_fov_) * 180.0f / kPi; }

  private:
    Vec3f position_, look_at_{0, 0, -1}, forward_{0, 0, -1}, right_{1, 0, 0}, up_{0, 1, 0};
    float tan_half_fov_ = 0.5f;
};

}  // namespace lvox
