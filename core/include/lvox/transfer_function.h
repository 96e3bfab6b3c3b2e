// Transfer function: Hounsfield units -> RGB single-scattering albedo and extinction sigma_t [1/mm].
//
// Piecewise-linear opacity and colour curves (constant beyond the end points), baked into a lookup
// table with uniform HU steps; sigma_t = opacity * density_scale * extinction_color (per RGB channel;
// the colour is constant over HU and white by default).
#pragma once

#include <vector>

#include "lvox/content_hash.h"
#include "lvox/vecmath.h"

namespace lvox {

struct OpacityPoint { float hu; float opacity; };
struct ColorPoint { float hu; RGB color; };

// What the table stores: gray extinction and the albedo at one HU value.
struct TFSample {
    float sigma_t = 0.0f;  // extinction [1/mm] before the extinction colour
    RGB albedo{0.0f};      // sigma_s / sigma_t
};

// Optical properties at a point of a medium: extinction per RGB channel and the albedo.
struct MediumSample {
    RGB sigma_t{0.0f};  // extinction [1/mm]
    RGB albedo{0.0f};   // sigma_s / sigma_t, per channel
};

class TransferFunction {
  public:
    TransferFunction() = default;
    // Throws std::invalid_argument (message names the curve and the point) on unsorted or
    // out-of-range control points.
    TransferFunction(std::vector<OpacityPoint> opacity, std::vector<ColorPoint> color, float density_scale,
                     int lut_size = 4096, RGB extinction_color = RGB(1.0f));

    // Exact piecewise-linear evaluation (reference for the table).
    TFSample evaluate_exact(float hu) const;
    // Table lookup with linear interpolation between entries: what the renderer uses.
    TFSample evaluate(float hu) const {
        float x = (hu - hu_lo_) * inv_step_;
        if (!(x > 0.0f)) return lut_.front();  // also maps NaN to the first entry
        if (x >= float(lut_.size() - 1)) return lut_.back();
        int i = int(x);
        float f = x - float(i);
        const TFSample &a = lut_[i], &b = lut_[i + 1];
        return {a.sigma_t + f * (b.sigma_t - a.sigma_t), a.albedo + (b.albedo - a.albedo) * f};
    }
    // Upper bound of the gray sigma_t over all HU in [hu0, hu1] (times max(extinction_color) for
    // the bound over channels): what the majorant grid stores.
    float max_sigma_t(float hu0, float hu1) const;
    // Lower bound of the gray sigma_t over all HU in [hu0, hu1] (times min(extinction_color) for the
    // bound over channels): what the majorant grid's floors store.
    float min_sigma_t(float hu0, float hu1) const;

    float density_scale() const { return density_scale_; }
    const RGB &extinction_color() const { return extinction_color_; }
    size_t bytes() const {
        size_t b = lut_.capacity() * sizeof(TFSample);
        for (const auto &row : sparse_max_) b += row.capacity() * sizeof(float);
        for (const auto &row : sparse_min_) b += row.capacity() * sizeof(float);
        return b;
    }
    // What the renderer sees of it: the table and its range (the control points are behind the table).
    void hash(ContentHasher &h) const {
        hash_extinction(h);
        hash_albedo(h);
    }
    // Its two halves: the extinction (what shapes the lvoxels and every transmittance) and the albedo
    // (what a colour-only edit changes; the point cloud re-derives only its sigma_s then).
    void hash_extinction(ContentHasher &h) const {
        std::vector<float> sigma_t(lut_.size());
        for (size_t i = 0; i < lut_.size(); ++i) sigma_t[i] = lut_[i].sigma_t;
        h.vector(sigma_t);
        h.value(hu_lo_);
        h.value(inv_step_);
        h.value(extinction_color_);
    }
    void hash_albedo(ContentHasher &h) const {
        std::vector<RGB> albedo(lut_.size());
        for (size_t i = 0; i < lut_.size(); ++i) albedo[i] = lut_[i].albedo;
        h.vector(albedo);
    }

  private:
    std::vector<OpacityPoint> opacity_;
    std::vector<ColorPoint> color_;
    float density_scale_ = 0.0f;
    RGB extinction_color_{1.0f};
    float hu_lo_ = 0.0f, inv_step_ = 1.0f;
    std::vector<TFSample> lut_{TFSample{}};
    // Sparse tables of maxima and minima over runs of 2^level table entries, for O(1) range bounds.
    std::vector<std::vector<float>> sparse_max_, sparse_min_;
};

}  // namespace lvox
