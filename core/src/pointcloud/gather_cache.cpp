#include "lvox/pointcloud/gather_cache.h"

#include <cmath>

#include "lvox/parallel.h"

namespace lvox {

void GatherCache::build(const Scene &scene, const PreprocessContext &ctx, int spacing, const GatherFn &gather,
                        RayCounters &counters, float refine_tolerance) {
    spacing_ = spacing;
    width_ = ctx.width;
    height_ = ctx.height;
    gx_ = width_ / spacing + 2;
    gy_ = height_ / spacing + 2;
    pixel_angle_ = 2.0f * scene.camera().tan_half_fov() / float(height_);
    records_.assign(size_t(gx_) * gy_, GatherRecord{});
    pixel_records_.assign(size_t(width_) * height_, GatherRecord{});
    gathered_ = interpolated_ = edge_gathered_ = 0;
    edge_records_.clear();
    edge_first_.clear();
    std::vector<RayCounters> per_row(gy_);
    std::vector<size_t> gathered_per_row(gy_, 0), interpolated_per_row(gy_, 0);
    // The corner's surface point: the camera ray through its film position (a pixel centre: never the
    // exact middle of the film, where symmetric scenes put seams) finds the surface it stands for.
    auto place = [&](int i, int j, GatherRecord &r, Vec3f &offset_p) -> bool {
        return place_at(scene, std::min(float(i * spacing_) + 0.5f, float(width_)),
                        std::min(float(j * spacing_) + 0.5f, float(height_)), r, offset_p);
    };
    auto gather_at = [&](int i, int j, RayCounters &c) {
        GatherRecord &r = records_[size_t(j) * gx_ + i];
        Vec3f p;
        if (!place(i, j, r, p)) return;
        PCG32 rng(mix64(ctx.seed ^ 0x6a09e667f3bcc908ull), size_t(j) * gx_ + i);
        r.E = gather(p, r.n, rng, c);
        r.valid = true;
    };
    // Error-driven placement: with a tolerance, corners are gathered on a grid twice as coarse first; a
    // corner between coarse ones is gathered too only where they disagree (another surface, or light
    // that changes by more than the tolerance), and interpolated from them elsewhere.
    const bool refine = refine_tolerance > 0.0f;
    parallel_for(size_t(gy_), ctx.threads, 1, [&](size_t b, size_t e) {
        for (size_t j = b; j < e; ++j) {
            if (ctx.cancelled()) return;
            if (refine && (j % 2)) continue;
            for (int i = 0; i < gx_; ++i) {
                if (refine && (i % 2)) continue;
                gather_at(i, int(j), per_row[j]);
                if (records_[j * size_t(gx_) + i].valid) gathered_per_row[j]++;
            }
        }
    });
    if (refine) {
        parallel_for(size_t(gy_), ctx.threads, 1, [&](size_t b, size_t e) {
            for (size_t jj = b; jj < e; ++jj) {
                if (ctx.cancelled()) return;
                const int j = int(jj);
                for (int i = 0; i < gx_; ++i) {
                    if (!(i % 2) && !(j % 2)) continue;  // a coarse corner
                    GatherRecord &r = records_[size_t(j) * gx_ + i];
                    Vec3f p;
                    if (!place(i, j, r, p)) continue;
                    // The coarse corners around it: two along a row or column, four on the diagonal.
                    const GatherRecord *nb[4];
                    int count = 0;
                    for (int dj = -(j % 2); dj <= (j % 2); dj += 2)
                        for (int di = -(i % 2); di <= (i % 2); di += 2) {
                            int ci = i + di, cj = j + dj;
                            if (ci >= 0 && cj >= 0 && ci < gx_ && cj < gy_) nb[count++] = &records_[size_t(cj) * gx_ + ci];
                        }
                    bool agree = count >= 2;
                    RGB sum(0.0f), lo(kInfinity), hi(0.0f);
                    for (int k = 0; k < count && agree; ++k) {
                        agree = accepts(*nb[k], r.p, r.n, 2.0f * r.footprint);
                        sum += nb[k]->E;
                        lo = min(lo, nb[k]->E);
                        hi = max(hi, nb[k]->E);
                    }
                    RGB mean = sum * (1.0f / float(std::max(count, 1)));
                    if (agree && max_component(hi - lo) <= refine_tolerance * max_component(mean) + 1e-6f) {
                        r.E = mean;
                        r.valid = true;
                        interpolated_per_row[jj]++;
                        continue;
                    }
                    PCG32 rng(mix64(ctx.seed ^ 0x6a09e667f3bcc908ull), size_t(j) * gx_ + i);
                    r.E = gather(p, r.n, rng, per_row[jj]);
                    r.valid = true;
                    gathered_per_row[jj]++;
                }
            }
        });
    }
    if (!ctx.cancelled()) gather_edges(scene, ctx, gather, per_row);
    for (const RayCounters &c : per_row) counters.add(c);
    for (size_t j = 0; j < size_t(gy_); ++j) {
        gathered_ += gathered_per_row[j];
        interpolated_ += interpolated_per_row[j];
    }
}

// The pixels whose centre no corner record fits. They gathered one by one while rendering (at a
// 4-pixel spacing on the demo, 2.8% of the pixels cast as many gather rays as the whole cache), yet
// they line up along silhouettes, so neighbours share a surface: within each block of spacing x
// spacing pixels, a pixel takes the gather of an earlier one it fits (the corners' own acceptance)
// and gathers only otherwise; camera samples look in their block's list too. Blocks are independent
// and visited in a fixed order: deterministic.
void GatherCache::gather_edges(const Scene &scene, const PreprocessContext &ctx, const GatherFn &gather,
                               std::vector<RayCounters> &per_row) {
    blocks_x_ = (width_ + spacing_ - 1) / spacing_;
    blocks_y_ = (height_ + spacing_ - 1) / spacing_;
    const int bx = blocks_x_, by = blocks_y_;
    std::vector<std::vector<GatherRecord>> rows{size_t(by)};
    std::vector<std::vector<uint32_t>> row_counts(size_t(by), std::vector<uint32_t>(size_t(bx), 0));
    parallel_for(size_t(by), ctx.threads, 1, [&](size_t b, size_t e) {
        for (size_t cj = b; cj < e; ++cj) {
            if (ctx.cancelled()) return;
            RayCounters &c = per_row[cj];  // corner rows (gy_) outnumber block rows
            std::vector<GatherRecord> &out = rows[cj];
            for (int ci = 0; ci < bx; ++ci) {
                const size_t first = out.size();
                for (int y = int(cj) * spacing_; y < std::min(height_, int(cj + 1) * spacing_); ++y)
                    for (int x = ci * spacing_; x < std::min(width_, (ci + 1) * spacing_); ++x) {
                        GatherRecord r;
                        Vec3f offset_p;
                        if (!place_at(scene, float(x) + 0.5f, float(y) + 0.5f, r, offset_p)) continue;
                        RGB E;
                        if (interpolate(float(x) / float(spacing_), float(y) / float(spacing_), r.p, r.n, r.footprint, E))
                            continue;
                        bool fits = false;
                        for (size_t k = first; k < out.size() && !fits; ++k) fits = accepts(out[k], r.p, r.n, r.footprint);
                        if (fits) continue;
                        PCG32 rng(mix64(ctx.seed ^ 0x3c6ef372fe94f82bull), size_t(y) * width_ + x);
                        r.E = gather(offset_p, r.n, rng, c);
                        r.valid = true;
                        out.push_back(r);
                        row_counts[cj][size_t(ci)]++;
                    }
            }
        }
    });
    edge_records_.clear();
    edge_first_.assign(size_t(bx) * by + 1, 0);
    for (int cj = 0; cj < by; ++cj) {
        for (int ci = 0; ci < bx; ++ci)
            edge_first_[size_t(cj) * bx + ci + 1] = edge_first_[size_t(cj) * bx + ci] + row_counts[cj][size_t(ci)];
        edge_records_.insert(edge_records_.end(), rows[cj].begin(), rows[cj].end());
    }
    edge_gathered_ = edge_records_.size();
}

bool GatherCache::edge_lookup(float x, float y, const Vec3f &p, const Vec3f &n, float footprint, RGB &E) const {
    if (edge_records_.empty()) return false;
    int bi = int(std::floor(x)) / spacing_, bj = int(std::floor(y)) / spacing_;
    if (bi < 0 || bj < 0 || bi >= blocks_x_ || bj >= blocks_y_) return false;
    const size_t b = size_t(bj) * blocks_x_ + bi;
    for (uint32_t k = edge_first_[b]; k < edge_first_[b + 1]; ++k)
        if (accepts(edge_records_[k], p, n, footprint)) {
            E = edge_records_[k].E;
            return true;
        }
    return false;
}

bool GatherCache::place_at(const Scene &scene, float x, float y, GatherRecord &r, Vec3f &offset_p) const {
    Ray ray = scene.camera().generate_ray(x, y, width_, height_);
    SurfaceInteraction si = scene.intersect(ray);
    if (!si.valid()) return false;
    if (max_component(scene.materials()[si.material].albedo) <= 0.0f) return false;
    Vec3f wo = -ray.d;
    r.n = dot(si.ng, wo) >= 0.0f ? si.ng : -si.ng;
    r.p = si.p;
    r.footprint = si.t * pixel_angle_;
    offset_p = scene.offset_point(si.p, si.ng, wo);
    return true;
}

bool GatherCache::accepts(const GatherRecord &r, const Vec3f &p, const Vec3f &n, float footprint) const {
    constexpr float kMinCos = 0.906f;  // 25 degrees
    if (!r.valid || dot(r.n, n) < kMinCos) return false;
    const float max_plane = 0.5f * float(spacing_) * footprint;  // off the record's tangent plane
    const float max_dist = 2.0f * float(spacing_) * footprint;
    Vec3f d = p - r.p;
    return std::fabs(dot(d, r.n)) <= max_plane && dot(d, d) <= max_dist * max_dist;
}

long GatherCache::pixel_of(const Scene &scene, const Ray &camera_ray) const {
    float x, y;
    if (!scene.camera().project(camera_ray.d, width_, height_, x, y)) return -1;
    int px = int(std::floor(x)), py = int(std::floor(y));
    if (px < 0 || py < 0 || px >= width_ || py >= height_) return -1;
    return long(py) * width_ + px;
}

bool GatherCache::lookup(const Scene &scene, const Ray &camera_ray, const Vec3f &p, const Vec3f &n, RGB &E) const {
    if (records_.empty()) return false;
    float x, y;
    if (!scene.camera().project(camera_ray.d, width_, height_, x, y)) return false;
    float fx = (x - 0.5f) / float(spacing_), fy = (y - 0.5f) / float(spacing_);
    const float footprint = length(p - camera_ray.o) * pixel_angle_;
    if (interpolate(fx, fy, p, n, footprint, E) || edge_lookup(x, y, p, n, footprint, E)) return true;
    long pix = pixel_of(scene, camera_ray);
    if (pix >= 0 && accepts(pixel_records_[size_t(pix)], p, n, footprint)) {
        E = pixel_records_[size_t(pix)].E;
        return true;
    }
    return false;
}

bool GatherCache::interpolate(float fx, float fy, const Vec3f &p, const Vec3f &n, float footprint, RGB &E) const {
    // A tent of radius `kRadius` cells over the records around the pixel: wider than bilinear, so
    // that each pixel averages several records' noise (indirect light varies slowly on a surface).
    constexpr float kRadius = 2.0f;
    const int i_lo = std::max(0, int(std::floor(fx - kRadius)) + 1), i_hi = std::min(gx_ - 1, int(std::floor(fx + kRadius)));
    const int j_lo = std::max(0, int(std::floor(fy - kRadius)) + 1), j_hi = std::min(gy_ - 1, int(std::floor(fy + kRadius)));
    RGB sum(0.0f);
    float wsum = 0.0f;
    for (int j = j_lo; j <= j_hi; ++j)
        for (int i = i_lo; i <= i_hi; ++i) {
            float w = std::max(0.0f, 1.0f - std::fabs(fx - float(i)) / kRadius) *
                      std::max(0.0f, 1.0f - std::fabs(fy - float(j)) / kRadius);
            if (!(w > 0.0f)) continue;
            const GatherRecord &r = records_[size_t(j) * gx_ + i];
            if (!accepts(r, p, n, footprint)) continue;
            sum += r.E * w;
            wsum += w;
        }
    if (!(wsum > 0.0f)) return false;
    E = sum * (1.0f / wsum);
    return true;
}

void GatherCache::remember(const Scene &scene, const Ray &camera_ray, const Vec3f &p, const Vec3f &n,
                           const RGB &E) const {
    if (pixel_records_.empty()) return;
    long pix = pixel_of(scene, camera_ray);
    if (pix < 0 || pixel_records_[size_t(pix)].valid) return;
    GatherRecord &r = pixel_records_[size_t(pix)];
    r.p = p;
    r.n = n;
    r.E = E;
    r.footprint = length(p - camera_ray.o) * pixel_angle_;
    r.valid = true;
}
}  // namespace lvox
