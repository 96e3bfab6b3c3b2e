#include "lvox/environment_light.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace lvox {

namespace {

constexpr double kPiD = 3.14159265358979323846;

// Index i of a normalised CDF (n + 1 values, cdf[0] = 0, cdf[n] = 1) with cdf[i] <= u < cdf[i + 1],
// and where u falls inside that cell, in [0, 1). Cells of zero probability are never returned.
int sample_cdf(const double *cdf, int n, double u, double &offset) {
    u = std::clamp(u, 0.0, std::nextafter(1.0, 0.0));
    int i = int(std::upper_bound(cdf, cdf + n + 1, u) - cdf) - 1;
    i = std::clamp(i, 0, n - 1);
    // Walk off zero-width cells that rounding at the ends may leave us on.
    while (i > 0 && !(cdf[i + 1] > cdf[i])) --i;
    while (i < n - 1 && !(cdf[i + 1] > cdf[i])) ++i;
    double width = cdf[i + 1] - cdf[i];
    offset = width > 0.0 ? std::clamp((u - cdf[i]) / width, 0.0, std::nextafter(1.0, 0.0)) : 0.5;
    return i;
}

// Builds a normalised CDF of the weights in place of `cdf` (n + 1 values); returns their sum.
// All-zero weights give a uniform CDF (such a row is never chosen, but stays well defined).
double build_cdf(const double *weights, int n, double *cdf) {
    cdf[0] = 0.0;
    for (int i = 0; i < n; ++i) cdf[i + 1] = cdf[i] + weights[i];
    double total = cdf[n];
    for (int i = 1; i <= n; ++i) cdf[i] = total > 0.0 ? cdf[i] / total : double(i) / n;
    cdf[n] = 1.0;
    return total;
}

}  // namespace

// ---- Construction: validate, then build the sampling distribution over the bilinear patches.
EnvironmentLight::EnvironmentLight(int width, int height, std::vector<RGB> texels,
                                   const std::array<float, 9> &world_from_local, const RGB &scale)
    : width_(width), height_(height), texels_(std::move(texels)), world_from_local_(world_from_local), scale_(scale) {
    if (width < 1 || height < 1)
        throw std::invalid_argument("environment map width and height must be >= 1, got width " +
                                    std::to_string(width) + ", height " + std::to_string(height));
    if (texels_.size() != size_t(width) * size_t(height))
        throw std::invalid_argument("environment map has " + std::to_string(texels_.size()) + " texels, expected " +
                                    std::to_string(width) + "x" + std::to_string(height));
    for (size_t i = 0; i < texels_.size(); ++i) {
        const RGB &t = texels_[i];
        if (!is_finite(t) || min_component(t) < 0.0f)
            throw std::invalid_argument("environment map texel (row " + std::to_string(i / size_t(width)) + ", column " +
                                        std::to_string(i % size_t(width)) + ") is " +
                                        (is_finite(t) ? "negative" : "not finite") + ": radiance must be finite and >= 0");
    }
    if (!is_finite(scale) || min_component(scale) < 0.0f)
        throw std::invalid_argument("environment scale must be finite and >= 0 (not negative)");
    // A rotation: R R^T = I (within 1e-3) and det R > 0 (no mirroring).
    const auto &R = world_from_local_;
    for (float r : R)
        if (!std::isfinite(r)) throw std::invalid_argument("environment world_from_local must be finite");
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            double d = double(R[3 * i]) * R[3 * j] + double(R[3 * i + 1]) * R[3 * j + 1] +
                       double(R[3 * i + 2]) * R[3 * j + 2];
            if (std::fabs(d - (i == j ? 1.0 : 0.0)) > 1e-3)
                throw std::invalid_argument("environment world_from_local must be a rotation (orthonormal rows)");
        }
    double det = double(R[0]) * (double(R[4]) * R[8] - double(R[5]) * R[7]) -
                 double(R[1]) * (double(R[3]) * R[8] - double(R[5]) * R[6]) +
                 double(R[2]) * (double(R[3]) * R[7] - double(R[4]) * R[6]);
    if (!(det > 0.0))
        throw std::invalid_argument("environment world_from_local must be a rotation (determinant > 0, not a mirror)");

    // Cells are the bilinear patches between texel centres: W in phi (cell x spans columns x and
    // x + 1, wrapping), H - 1 in theta between rows (one cell over [0, pi] for a single row).
    // A cell's weight is the largest luminance of its 4 corners times its solid angle, so the pdf is
    // > 0 wherever Le is (the bilinear value never exceeds its largest corner). Inside a cell phi and
    // cos(theta) are uniform, so the solid-angle pdf is constant there: weight / (total * solid angle).
    const int rows = theta_cells(), cols = width_;
    cos_theta_.resize(size_t(rows) + 1);
    for (int i = 0; i <= rows; ++i) cos_theta_[i] = std::cos(kPiD * double(i) / double(rows));
    cos_theta_[0] = 1.0;
    cos_theta_[rows] = -1.0;
    const double dphi = 2.0 * kPiD / double(cols);

    cell_max_.assign(size_t(rows) * cols, 0.0f);
    conditional_cdf_.assign(size_t(rows) * (cols + 1), 0.0);
    marginal_cdf_.assign(size_t(rows) + 1, 0.0);
    std::vector<double> row_weight(rows), cell_weight(cols);
    auto lum = [&](int x, int y) { return luminance(texels_[size_t(y) * cols + x] * scale_); };
    for (int i = 0; i < rows; ++i) {
        const int y0 = i, y1 = height_ > 1 ? i + 1 : i;
        for (int j = 0; j < cols; ++j) {
            const int x0 = j, x1 = (j + 1) % cols;
            float m = std::max(std::max(lum(x0, y0), lum(x1, y0)), std::max(lum(x0, y1), lum(x1, y1)));
            cell_max_[size_t(i) * cols + j] = std::max(m, 0.0f);
            cell_weight[j] = double(cell_max_[size_t(i) * cols + j]);
        }
        double row_sum = build_cdf(cell_weight.data(), cols, &conditional_cdf_[size_t(i) * (cols + 1)]);
        row_weight[i] = row_sum * dphi * (cos_theta_[i] - cos_theta_[i + 1]);
    }
    total_weight_ = build_cdf(row_weight.data(), rows, marginal_cdf_.data());
    // Each texel and the scale may be finite while their product is not (1e30 x 1e10): that light
    // would sample with NaN pdfs and render black without a word.
    for (size_t i = 0; i < texels_.size(); ++i)
        if (!is_finite(texels_[i] * scale_))
            throw std::invalid_argument("environment map texel (row " + std::to_string(i / size_t(width)) + ", column " +
                                        std::to_string(i % size_t(width)) +
                                        ") times the scale overflows float: give a smaller intensity or map");
    if (!std::isfinite(total_weight_))
        throw std::invalid_argument("environment map's total radiance times the scale overflows: give a smaller "
                                    "intensity or map");
}

// ---- Frames: world_from_local is row-major; its transpose is its inverse. In double: Le is steep
// next to a bright texel, and the angles below are taken in double too.
EnvironmentLight::Vec3d EnvironmentLight::to_local(const Vec3f &w) const {
    const auto &R = world_from_local_;
    const double x = w.x, y = w.y, z = w.z;
    return {R[0] * x + R[3] * y + R[6] * z, R[1] * x + R[4] * y + R[7] * z, R[2] * x + R[5] * y + R[8] * z};
}

Vec3f EnvironmentLight::to_world(const Vec3d &d) const {
    const auto &R = world_from_local_;
    return {float(R[0] * d.x + R[1] * d.y + R[2] * d.z), float(R[3] * d.x + R[4] * d.y + R[5] * d.z),
            float(R[6] * d.x + R[7] * d.y + R[8] * d.z)};
}

// Mitsuba's direction_to_uv: u = atan2(x, -z) / 2pi wrapped to [0, 1), v = theta / pi. theta by
// atan2 rather than acos(y): exact near the poles and the same for any length of d.
void EnvironmentLight::direction_to_uv(const Vec3d &d, double &u, double &v) {
    u = std::atan2(d.x, -d.z) * (0.5 / kPiD);
    u -= std::floor(u);
    if (u >= 1.0) u = 0.0;
    v = std::atan2(std::sqrt(d.x * d.x + d.z * d.z), d.y) * (1.0 / kPiD);
    // A NaN direction (never from a valid ray) must not become an index out of the map.
    if (!(u >= 0.0 && u < 1.0)) u = 0.0;
    if (!(v >= 0.0 && v <= 1.0)) v = 0.0;
}

// ---- Lookup: Mitsuba's envmap filtering. Column x has its centre at u = (x + 0.5) / W and phi
// wraps from the last column to the first; row y sits at v = y / (H - 1) (align corners).
RGB EnvironmentLight::lookup(double u, double v) const {
    const double fx = u * double(width_) - 0.5;
    const double x0f = std::floor(fx);
    const float tx = float(fx - x0f);
    int x0 = int(x0f) % width_;
    if (x0 < 0) x0 += width_;
    const int x1 = (x0 + 1) % width_;
    int y0 = 0, y1 = 0;
    float ty = 0.0f;
    if (height_ > 1) {
        const double fy = std::clamp(v, 0.0, 1.0) * double(height_ - 1);
        y0 = std::min(int(std::floor(fy)), height_ - 2);
        y1 = y0 + 1;
        ty = float(fy - double(y0));
    }
    auto at = [&](int x, int y) -> const RGB & { return texels_[size_t(y) * width_ + x]; };
    RGB top = at(x0, y0) * (1.0f - tx) + at(x1, y0) * tx;
    RGB bottom = at(x0, y1) * (1.0f - tx) + at(x1, y1) * tx;
    return top * (1.0f - ty) + bottom * ty;
}

RGB EnvironmentLight::Le(const Vec3f &w) const {
    double u, v;
    direction_to_uv(to_local(w), u, v);
    return lookup(u, v) * scale_;
}

// The sampling cell holding a local direction: the same edges sample() draws between.
void EnvironmentLight::cell_of(const Vec3d &d, int &row, int &col) const {
    double u, v;
    direction_to_uv(d, u, v);
    col = int(std::floor(u * double(width_) - 0.5)) % width_;
    if (col < 0) col += width_;
    const int rows = theta_cells();
    row = std::clamp(int(std::floor(v * double(rows))), 0, rows - 1);
}

float EnvironmentLight::pdf(const Vec3f &w) const {
    if (black()) return 0.0f;
    int row, col;
    cell_of(to_local(w), row, col);
    return float(double(cell_max_[size_t(row) * width_ + col]) / total_weight_);
}

// ---- Sampling: a theta cell from the marginal, a phi cell from its conditional, then a point
// uniform in phi and cos(theta) inside the cell (each u reused for its offset inside the cell).
LightSample EnvironmentLight::sample(float u1, float u2, float scene_radius) const {
    LightSample ls;
    if (black()) return ls;
    const int rows = theta_cells(), cols = width_;
    double du1, du2;
    const int row = sample_cdf(marginal_cdf_.data(), rows, double(u1), du1);
    const int col = sample_cdf(&conditional_cdf_[size_t(row) * (cols + 1)], cols, double(u2), du2);
    const double phi = 2.0 * kPiD * (double(col) + 0.5 + du2) / double(cols);
    const double cos_theta = std::clamp(cos_theta_[row] + (cos_theta_[row + 1] - cos_theta_[row]) * du1, -1.0, 1.0);
    const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
    const Vec3d d{std::sin(phi) * sin_theta, cos_theta, -std::cos(phi) * sin_theta};
    ls.wi = normalize(to_world(d));
    ls.dist = 4.0f * scene_radius;
    ls.delta = false;
    // The density of the cell the direction lands in (the one drawn, but for rounding on an edge),
    // so that sample() and pdf() agree exactly, as MIS needs.
    ls.pdf = pdf(ls.wi);
    ls.L = ls.pdf > 0.0f ? Le(ls.wi) : RGB(0.0f);
    return ls;
}

}  // namespace lvox
