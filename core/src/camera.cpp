#include "lvox/camera.h"

#include <stdexcept>

namespace lvox {

PinholeCamera::PinholeCamera(const Vec3f &position, const Vec3f &look_at, const Vec3f &up, float fov_y_degrees)
    : position_(position), look_at_(look_at) {
    Vec3f f = look_at - position;
    if (!(length(f) > 0.0f)) throw std::invalid_argument("camera look_at equals its position");
    if (!(fov_y_degrees > 0.0f && fov_y_degrees < 180.0f))
        throw std::invalid_argument("camera fov_y must be in (0, 180) degrees");
    forward_ = normalize(f);
    Vec3f r = cross(forward_, up);
    if (!(length(r) > 1e-6f * length(up))) throw std::invalid_argument("camera up is parallel to the view direction");
    right_ = normalize(r);
    up_ = cross(right_, forward_);
    tan_half_fov_ = std::tan(0.5f * fov_y_degrees * kPi / 180.0f);
}

}  // namespace lvox
