// Gathers shared between neighbouring pixels: the indirect light at the surfaces the camera sees is
// gathered once per k x k block corner (on the film) and interpolated bilinearly in between, from the
// corners that lie on the same surface (normals within 25 degrees, within a fraction of a block's
// footprint of the corner's tangent plane). Pixels with no such corner (silhouettes, thin parts) are
// gathered while the cache is built, once per patch of such pixels on one surface within a block, and
// a camera sample that fits neither gathers itself. This is
// the irradiance interpolation of production PBGI, done on the film: it trades the per-pixel noise of
// 128-ray gathers for a smooth field, at k^2 times fewer gather rays.
#pragma once

#include <functional>
#include <vector>

#include "lvox/integrator.h"

namespace lvox {

struct GatherRecord {
    Vec3f p, n;        // the surface point and its normal facing the camera
    RGB E{0.0f};       // gathered indirect irradiance / pi (what albedo multiplies)
    float footprint = 0;  // world size of one pixel there
    bool valid = false;
};

class GatherCache {
  public:
    // gather(p, n, rng) returns the indirect irradiance / pi at a surface point.
    using GatherFn = std::function<RGB(const Vec3f &p, const Vec3f &n, PCG32 &rng, RayCounters &counters)>;

    // refine_tolerance > 0: error-driven placement (a coarse grid first, refined where its corners
    // disagree by more than this fraction of their light, or lie on other surfaces); 0: every corner.
    void build(const Scene &scene, const PreprocessContext &ctx, int spacing, const GatherFn &gather,
               RayCounters &counters, float refine_tolerance = 0.0f);
    size_t gathered() const { return gathered_; }
    size_t interpolated() const { return interpolated_; }
    size_t edge_gathered() const { return edge_gathered_; }  // gathers for pixels no corner fits
    bool empty() const { return records_.empty(); }
    size_t size() const { return records_.size(); }
    size_t bytes() const {
        return (records_.capacity() + pixel_records_.capacity() + edge_records_.capacity()) * sizeof(GatherRecord);
    }
    // Interpolated irradiance / pi at the camera ray's hit p (normal n, facing the camera); false when
    // no corner of the pixel's block lies on the same surface.
    bool lookup(const Scene &scene, const Ray &camera_ray, const Vec3f &p, const Vec3f &n, RGB &E) const;
    // A pixel's own gather, kept for its later samples (edges, where no corner fits, gather once per
    // pixel rather than once per sample). Only the thread rendering the pixel's tile touches it, and
    // passes are separated by a barrier, so this needs no lock and stays deterministic.
    void remember(const Scene &scene, const Ray &camera_ray, const Vec3f &p, const Vec3f &n, const RGB &E) const;

  private:
    int spacing_ = 1, gx_ = 0, gy_ = 0, width_ = 1, height_ = 1;
    size_t gathered_ = 0, interpolated_ = 0, edge_gathered_ = 0;
    float pixel_angle_ = 0;
    std::vector<GatherRecord> records_;
    mutable std::vector<GatherRecord> pixel_records_;
    // Edge gathers by block of spacing x spacing pixels: block b's are [edge_first_[b], edge_first_[b + 1]).
    std::vector<GatherRecord> edge_records_;
    std::vector<uint32_t> edge_first_;
    int blocks_x_ = 0, blocks_y_ = 0;
    bool edge_lookup(float x, float y, const Vec3f &p, const Vec3f &n, float footprint, RGB &E) const;
    // The surface the camera ray through film position (x, y) sees: the record's p, n (facing the camera)
    // and footprint, and the point to gather from; false for no surface or a black one.
    bool place_at(const Scene &scene, float x, float y, GatherRecord &r, Vec3f &offset_p) const;
    bool accepts(const GatherRecord &r, const Vec3f &p, const Vec3f &n, float footprint) const;
    // The tent-weighted corner records around film position (fx, fy) in record units.
    bool interpolate(float fx, float fy, const Vec3f &p, const Vec3f &n, float footprint, RGB &E) const;
    void gather_edges(const Scene &scene, const PreprocessContext &ctx, const GatherFn &gather,
                      std::vector<RayCounters> &per_row);
    long pixel_of(const Scene &scene, const Ray &camera_ray) const;
};

}  // namespace lvox
