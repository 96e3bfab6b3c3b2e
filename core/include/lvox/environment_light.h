// An environment light: radiance arriving from every direction at infinity, read from a
// latitude-longitude RGB map. The mapping, the filtering and the rotation follow Mitsuba 3's
// `envmap` exactly, so the same map lights a scene the same way in both renderers:
//   local direction d = (sin phi sin theta, cos theta, -cos phi sin theta), u = phi / 2pi, v = theta / pi;
//   bilinear lookup, texel-centred and periodic in phi, align-corners in theta (row 0 is the +Y pole,
//   the last row the -Y pole); a map of one row does not depend on theta.
// Directions are importance sampled from a piecewise-constant distribution over the bilinear patches
// between texel centres (see the .cpp), whose pdf is > 0 wherever Le is.
#pragma once

#include <array>
#include <vector>

#include "lvox/lights.h"
#include "lvox/vecmath.h"

namespace lvox {

class EnvironmentLight {
  public:
    // `texels`: width * height linear RGB radiances, row-major, top row (theta = 0) first.
    // `world_from_local`: a 3x3 rotation, row-major. Throws std::invalid_argument on bad input.
    EnvironmentLight(int width, int height, std::vector<RGB> texels, const std::array<float, 9> &world_from_local,
                     const RGB &scale);

    // Radiance arriving from the world direction w (toward the sky; any length but zero).
    RGB Le(const Vec3f &w) const;
    // A direction drawn from the importance distribution: wi, L = Le(wi), the solid-angle pdf, and
    // dist = 4 * scene_radius (far enough to leave the scene, like the directional light). pdf 0: no sample.
    LightSample sample(float u1, float u2, float scene_radius) const;
    // The solid-angle density of sample() for the world direction w (any length but zero).
    float pdf(const Vec3f &w) const;
    // True when the map is black everywhere (an empty light: callers skip it).
    bool black() const { return total_weight_ <= 0.0; }

    int width() const { return width_; }
    int height() const { return height_; }
    const std::vector<RGB> &texels() const { return texels_; }
    const std::array<float, 9> &world_from_local() const { return world_from_local_; }
    const RGB &scale() const { return scale_; }

  private:
    // Sampling cells: W in phi (between texel centres x and x+1, wrapping), max(H-1, 1) in theta.
    int theta_cells() const { return height_ > 1 ? height_ - 1 : 1; }
    struct Vec3d {
        double x, y, z;
    };
    Vec3d to_local(const Vec3f &w) const;
    Vec3f to_world(const Vec3d &d) const;
    static void direction_to_uv(const Vec3d &d, double &u, double &v);
    RGB lookup(double u, double v) const;  // bilinear, unscaled
    void cell_of(const Vec3d &d_local, int &row, int &col) const;

    int width_, height_;
    std::vector<RGB> texels_;
    std::array<float, 9> world_from_local_;
    RGB scale_;
    // Per cell (row-major, theta_cells() x width_): max corner luminance of the scaled map.
    std::vector<float> cell_max_;
    std::vector<double> cos_theta_;   // cos of the cell edges in theta, theta_cells() + 1 values
    std::vector<double> marginal_cdf_;     // over theta cells, normalised, theta_cells() + 1 values
    std::vector<double> conditional_cdf_;  // per theta cell, over phi cells, (width_ + 1) values each
    double total_weight_ = 0.0;            // sum of cell_max * solid angle
};

}  // namespace lvox
