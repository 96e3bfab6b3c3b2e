#include "lvox/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace lvox {

namespace {

template <typename P>
void check_sorted(const std::vector<P> &pts, const char *curve) {
    if (pts.empty()) throw std::invalid_argument(std::string(curve) + ": needs at least one control point");
    for (size_t i = 0; i < pts.size(); ++i) {
        if (!std::isfinite(pts[i].hu))
            throw std::invalid_argument(std::string(curve) + "[" + std::to_string(i) + "]: HU is not finite");
        if (i > 0 && !(pts[i].hu > pts[i - 1].hu))
            throw std::invalid_argument(std::string(curve) + "[" + std::to_string(i) + "]: HU " +
                                        std::to_string(pts[i].hu) + " is not greater than the previous point's " +
                                        std::to_string(pts[i - 1].hu) + " (points must be sorted by HU)");
    }
}

// Index of the segment [pts[i], pts[i+1]] holding hu, and the blend factor within it.
template <typename P>
void locate(const std::vector<P> &pts, float hu, size_t &i, float &f) {
    if (hu <= pts.front().hu) { i = 0; f = 0.0f; return; }
    if (hu >= pts.back().hu) { i = pts.size() - 1; f = 0.0f; return; }
    auto it = std::upper_bound(pts.begin(), pts.end(), hu, [](float h, const P &p) { return h < p.hu; });
    i = size_t(it - pts.begin()) - 1;
    f = (hu - pts[i].hu) / (pts[i + 1].hu - pts[i].hu);
}

}  // namespace

TransferFunction::TransferFunction(std::vector<OpacityPoint> opacity, std::vector<ColorPoint> color,
                                   float density_scale, int lut_size, RGB extinction_color)
    : opacity_(std::move(opacity)), color_(std::move(color)), density_scale_(density_scale),
      extinction_color_(extinction_color) {
    check_sorted(opacity_, "opacity");
    check_sorted(color_, "color");
    for (size_t i = 0; i < opacity_.size(); ++i)
        if (!(opacity_[i].opacity >= 0.0f && opacity_[i].opacity <= 1.0f))
            throw std::invalid_argument("opacity[" + std::to_string(i) + "]: opacity must be in [0, 1]");
    for (size_t i = 0; i < color_.size(); ++i)
        for (int c = 0; c < 3; ++c)
            if (!(color_[i].color[c] >= 0.0f && color_[i].color[c] <= 1.0f))
                throw std::invalid_argument("color[" + std::to_string(i) + "]: albedo must be in [0, 1]");
    if (!(density_scale >= 0.0f) || !std::isfinite(density_scale))
        throw std::invalid_argument("density_scale must be finite and >= 0");
    if (!(min_component(extinction_color) >= 0.0f && max_component(extinction_color) <= 1.0f &&
          max_component(extinction_color) > 0.0f))
        throw std::invalid_argument("extinction_color must be in [0, 1] per channel, not all zero");
    if (lut_size < 2) throw std::invalid_argument("lut_size must be >= 2");

    // The table spans every control point; beyond it the curves are constant.
    hu_lo_ = std::min(opacity_.front().hu, color_.front().hu);
    float hu_hi = std::max(opacity_.back().hu, color_.back().hu);
    if (!(hu_hi > hu_lo_)) hu_hi = hu_lo_ + 1.0f;
    float step = (hu_hi - hu_lo_) / float(lut_size - 1);
    inv_step_ = 1.0f / step;
    lut_.resize(lut_size);
    for (int i = 0; i < lut_size; ++i) lut_[i] = evaluate_exact(hu_lo_ + step * float(i));

    // Sparse tables for range maxima and minima of sigma_t over table entries.
    sparse_max_.clear();
    sparse_min_.clear();
    std::vector<float> level(lut_size);
    for (int i = 0; i < lut_size; ++i) level[i] = lut_[i].sigma_t;
    sparse_max_.push_back(level);
    sparse_min_.push_back(level);
    for (int width = 2; width <= lut_size; width *= 2) {
        const auto &prev_max = sparse_max_.back(), &prev_min = sparse_min_.back();
        std::vector<float> next_max(lut_size - width + 1), next_min(lut_size - width + 1);
        for (size_t i = 0; i < next_max.size(); ++i) {
            next_max[i] = std::max(prev_max[i], prev_max[i + width / 2]);
            next_min[i] = std::min(prev_min[i], prev_min[i + width / 2]);
        }
        sparse_max_.push_back(std::move(next_max));
        sparse_min_.push_back(std::move(next_min));
    }
}

TFSample TransferFunction::evaluate_exact(float hu) const {
    TFSample s;
    if (opacity_.empty()) return s;
    size_t i;
    float f;
    locate(opacity_, hu, i, f);
    float a = (f == 0.0f) ? opacity_[i].opacity : opacity_[i].opacity + f * (opacity_[i + 1].opacity - opacity_[i].opacity);
    locate(color_, hu, i, f);
    RGB c = (f == 0.0f) ? color_[i].color : color_[i].color + (color_[i + 1].color - color_[i].color) * f;
    s.sigma_t = a * density_scale_;
    s.albedo = c;
    return s;
}

namespace {

// The table entries bracketing [hu0, hu1] (linear interpolation stays between its two end entries),
// and the sparse-table level whose two runs of 2^level entries cover them.
struct EntryRange {
    int i0, i1, level;
};

EntryRange bracket(float hu0, float hu1, float hu_lo, float inv_step, int n) {
    float x0 = (hu0 - hu_lo) * inv_step, x1 = (hu1 - hu_lo) * inv_step;
    int i0 = std::clamp(int(std::floor(x0)), 0, n - 1);
    int i1 = std::clamp(int(std::ceil(x1)), 0, n - 1);
    if (i1 < i0) std::swap(i0, i1);
    int len = i1 - i0 + 1, level = 0;
    while ((2 << level) <= len) ++level;
    return {i0, i1, level};
}

}  // namespace

float TransferFunction::max_sigma_t(float hu0, float hu1) const {
    if (sparse_max_.empty()) return 0.0f;
    EntryRange r = bracket(hu0, hu1, hu_lo_, inv_step_, int(lut_.size()));
    const auto &row = sparse_max_[r.level];
    return std::max(row[r.i0], row[r.i1 - (1 << r.level) + 1]);
}

float TransferFunction::min_sigma_t(float hu0, float hu1) const {
    if (sparse_min_.empty()) return 0.0f;
    EntryRange r = bracket(hu0, hu1, hu_lo_, inv_step_, int(lut_.size()));
    const auto &row = sparse_min_[r.level];
    return std::min(row[r.i0], row[r.i1 - (1 << r.level) + 1]);
}

}  // namespace lvox
