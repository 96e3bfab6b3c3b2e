#include "lvox/scene.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

namespace lvox {

void Scene::check_mutable() const {
    if (renders_in_flight_.load() > 0) throw std::logic_error("the scene cannot change while a render is running");
}

uint32_t Scene::add_material(const Material &m) {
    check_mutable();
    if (!is_finite(m.albedo) || !is_finite(m.emission) || min_component(m.albedo) < 0.0f ||
        max_component(m.albedo) > 1.0f || min_component(m.emission) < 0.0f)
        throw std::invalid_argument("material albedo must be in [0, 1] and emission finite and >= 0");
    materials_.push_back(m);
    built_ = false;
    return uint32_t(materials_.size() - 1);
}

size_t Scene::add_mesh(const float *positions, size_t vertex_count, const int32_t *indices, size_t triangle_count,
                       uint32_t material, const Transform &world_from_object) {
    check_mutable();
    if (material >= materials_.size()) throw std::invalid_argument("mesh material index out of range");
    size_t added = 0;
    for (size_t t = 0; t < triangle_count; ++t) {
        Vec3f v[3];
        for (int c = 0; c < 3; ++c) {
            int32_t idx = indices[3 * t + c];
            if (idx < 0 || size_t(idx) >= vertex_count)
                throw std::invalid_argument("triangle " + std::to_string(t) + " has vertex index " +
                                            std::to_string(idx) + " outside [0, " + std::to_string(vertex_count) + ")");
            const float *p = positions + 3 * size_t(idx);
            v[c] = world_from_object.apply_point({p[0], p[1], p[2]});
        }
        Vec3f n = cross(v[1] - v[0], v[2] - v[0]);
        if (!is_finite(v[0]) || !is_finite(v[1]) || !is_finite(v[2]) || !(length(n) > 0.0f) || !is_finite(n)) {
            stats_.degenerate_triangles_skipped++;
            continue;
        }
        soup_.add(v[0], v[1], v[2], material);
        ++added;
    }
    built_ = false;
    return added;
}

void Scene::add_quad_light(const Vec3f &corner, const Vec3f &edge_u, const Vec3f &edge_v, const RGB &radiance) {
    check_mutable();
    if (!(length(cross(edge_u, edge_v)) > 0.0f)) throw std::invalid_argument("quad light edges are parallel or zero");
    if (!is_finite(radiance) || min_component(radiance) < 0.0f)
        throw std::invalid_argument("quad light radiance must be finite and >= 0");
    uint32_t mat = add_material(Material{RGB(0.0f), radiance});
    Vec3f a = corner, b = corner + edge_u, c = corner + edge_u + edge_v, d = corner + edge_v;
    soup_.add(a, b, c, mat);  // winding keeps the normal along edge_u x edge_v
    soup_.add(a, c, d, mat);
    built_ = false;
}

void Scene::add_delta_light(const DeltaLight &light) {
    check_mutable();
    if (!is_finite(light.intensity) || min_component(light.intensity) < 0.0f)
        throw std::invalid_argument("light intensity must be finite and >= 0");
    DeltaLight l = light;
    if (l.type != DeltaLightType::Point) {
        if (!(length(l.direction) > 0.0f)) throw std::invalid_argument("light direction must be non-zero");
        l.direction = normalize(l.direction);
    }
    delta_lights_.push_back(l);
}

void Scene::add_medium(std::shared_ptr<const GridMedium> medium) {
    check_mutable();
    media_.push_back(std::move(medium));
    built_ = false;
}

void Scene::build() {
    check_mutable();
    auto start = std::chrono::steady_clock::now();
    bvh_.build(soup_);
    area_lights_.build(soup_, materials_);
    bounds_ = bvh_.bounds();
    min_voxel_size_ = kInfinity;
    stats_.voxel_bytes = stats_.majorant_bytes = stats_.majorant_blocks = stats_.majorant_empty_blocks = 0;
    active_media_.clear();
    for (const auto &m : media_) {
        if (m->majorant().max_value() > 0.0f) active_media_.push_back(m.get());
        bounds_.expand(m->world_bounds());
        min_voxel_size_ = std::min(min_voxel_size_, m->min_voxel_size());
        stats_.voxel_bytes += m->grid().bytes() + m->albedo_grid().bytes();
        stats_.majorant_bytes += m->majorant().bytes();
        stats_.majorant_blocks += size_t(m->majorant().bx()) * m->majorant().by() * m->majorant().bz();
        stats_.majorant_empty_blocks += m->majorant().empty_blocks();
    }
    if (!std::isfinite(min_voxel_size_)) min_voxel_size_ = 1.0f;
    // The content and the lights, not the camera: sizes that follow it (the surfels' default radius,
    // ray offsets, the reach of directional shadow rays) stay put when only the camera moves, so a
    // point cloud made for one view is the very cloud another view would make.
    Bounds3f content = bounds_;
    for (const auto &l : delta_lights_)
        if (l.type != DeltaLightType::Directional) content.expand(l.position);
    scene_radius_ = content.empty() ? 1.0f : std::max(0.5f * length(content.extent()), 1e-3f);
    stats_.triangles = soup_.size();
    stats_.emissive_triangles = area_lights_.count();
    stats_.bvh_nodes = bvh_.node_count();
    stats_.bvh_bytes = bvh_.bytes();
    stats_.triangle_bytes = soup_.bytes();
    stats_.media = media_.size();
    built_ = true;
    stats_.build_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void Scene::compute_hashes() const {
    if (!built_) throw std::logic_error("content_hash() needs a built scene");
    std::call_once(hash_once_, [&] {
        // What both hashes share, hashed once; then the media, with and without their albedo.
        ContentHasher h;
        h.vector(soup_.v0);
        h.vector(soup_.e1);
        h.vector(soup_.e2);
        h.vector(soup_.material);
        h.vector(materials_);
        h.value(delta_lights_.size());
        for (const DeltaLight &l : delta_lights_) {  // field by field: no padding bytes in the hash
            h.value(l.type);
            h.value(l.position);
            h.value(l.direction);
            h.value(l.intensity);
            h.value(l.cos_cone);
            h.value(l.cos_falloff);
        }
        h.value(background_);
        // The environment lights surfels and lvoxels like the other lights: in both hashes.
        h.value(environment_ != nullptr);
        h.value(environment_visible_);
        if (environment_) {
            h.value(environment_->width());
            h.value(environment_->height());
            h.vector(environment_->texels());
            h.value(environment_->scale());
            h.value(environment_->world_from_local());
        }
        h.value(media_.size());
        for (bool with_albedo : {true, false}) {
            ContentHasher hm = h;
            for (const auto &m : media_) m->hash(hm, with_albedo);
            (with_albedo ? content_hash_ : extinction_hash_) = hm.digest();
        }
    });
}

uint64_t Scene::content_hash() const {
    compute_hashes();
    return content_hash_;
}

uint64_t Scene::extinction_hash() const {
    compute_hashes();
    return extinction_hash_;
}

SurfaceInteraction Scene::intersect(const Ray &ray, float tmax) const {
    SurfaceInteraction si;
    TriangleHit h = bvh_.intersect(soup_, ray, 0.0f, tmax);
    if (!h.valid()) return si;
    si.t = h.t;
    si.prim = h.prim;
    si.p = soup_.v0[h.prim] + soup_.e1[h.prim] * h.b1 + soup_.e2[h.prim] * h.b2;
    si.ng = soup_.geometric_normal(h.prim);
    si.material = soup_.material[h.prim];
    return si;
}

void Scene::medium_rays(const Ray &ray, std::vector<MediumRay> &out) const {
    out.clear();
    for (const GridMedium *m : active_media_) {
        Vec3f inv_d = safe_inverse(ray.d);
        float t0, t1;
        if (m->world_bounds().intersect(ray.o, inv_d, 0.0f, kInfinity, t0, t1)) out.push_back({m, m->to_voxel(ray)});
    }
}

void Scene::active_segments(const std::vector<MediumRay> &rays, float tmin, float tmax,
                            std::vector<ActiveSegment> &out) const {
    out.clear();
    for (const MediumRay &mr : rays) {
        float lo = tmin, hi = tmax;
        if (mr.medium->clipped() && !mr.medium->clip_interval(mr.voxel_ray, lo, hi)) continue;
        mr.medium->majorant().traverse(mr.voxel_ray, lo, hi, [&](float t0, float t1, float sigma_maj) {
            if (sigma_maj > 0.0f) {
                // Merge with the previous piece when contiguous (same medium, consecutive blocks).
                if (!out.empty() && out.back().t1 >= t0 - 1e-6f * std::fabs(t0) && out.back().t0 <= t0)
                    out.back().t1 = std::max(out.back().t1, t1);
                else
                    out.push_back({t0, t1});
            }
            return true;
        });
    }
    if (rays.size() > 1 && out.size() > 1) {
        std::sort(out.begin(), out.end(), [](const ActiveSegment &a, const ActiveSegment &b) { return a.t0 < b.t0; });
        size_t w = 0;
        for (size_t r = 1; r < out.size(); ++r) {
            if (out[r].t0 <= out[w].t1) out[w].t1 = std::max(out[w].t1, out[r].t1);
            else out[++w] = out[r];
        }
        out.resize(w + 1);
    }
}

void Scene::majorant_pieces(const std::vector<MediumRay> &rays, float tmin, float tmax,
                            std::vector<MajorantPiece> &out) const {
    out.clear();
    if (rays.size() == 1) {
        float lo = tmin, hi = tmax;
        if (rays[0].medium->clipped() && !rays[0].medium->clip_interval(rays[0].voxel_ray, lo, hi)) return;
        rays[0].medium->majorant().traverse(rays[0].voxel_ray, lo, hi, [&](float t0, float t1, float s) {
            if (s > 0.0f) out.push_back({t0, t1, s});
            return true;
        });
        return;
    }
    // Several media: cut the ray at every piece border of every medium and sum the bounds.
    thread_local std::vector<MajorantPiece> all;
    thread_local std::vector<float> cuts;
    all.clear();
    cuts.clear();
    for (const MediumRay &mr : rays) {
        float lo = tmin, hi = tmax;
        if (mr.medium->clipped() && !mr.medium->clip_interval(mr.voxel_ray, lo, hi)) continue;
        mr.medium->majorant().traverse(mr.voxel_ray, lo, hi, [&](float t0, float t1, float s) {
            if (s > 0.0f) {
                all.push_back({t0, t1, s});
                cuts.push_back(t0);
                cuts.push_back(t1);
            }
            return true;
        });
    }
    std::sort(cuts.begin(), cuts.end());
    cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
    for (size_t i = 0; i + 1 < cuts.size(); ++i) {
        float a = cuts[i], b = cuts[i + 1], mid = 0.5f * (a + b), sum = 0.0f;
        for (const MajorantPiece &p : all)
            if (p.t0 <= mid && mid < p.t1) sum += p.sigma_maj;
        if (sum <= 0.0f) continue;
        if (!out.empty() && out.back().t1 == a && out.back().sigma_maj == sum) out.back().t1 = b;
        else out.push_back({a, b, sum});
    }
}

const GridMedium *Scene::scattering_medium(const std::vector<MediumRay> &rays, float t, float u) const {
    if (rays.empty()) return nullptr;
    if (rays.size() == 1) return rays[0].medium;
    float weights[64];
    float total = 0.0f;
    size_t n = std::min<size_t>(rays.size(), 64);
    for (size_t i = 0; i < n; ++i) {
        MediumSample s = rays[i].medium->sample_voxel(rays[i].voxel_ray.at(t));
        weights[i] = max_component(s.sigma_t * s.albedo);
        total += weights[i];
    }
    if (!(total > 0.0f)) return rays[0].medium;
    float pick = u * total, acc = 0.0f;
    for (size_t i = 0; i < n; ++i) {
        acc += weights[i];
        if (pick < acc) return rays[i].medium;
    }
    return rays[n - 1].medium;
}

MediumSample Scene::sample_media(const std::vector<MediumRay> &rays, float t) const {
    if (rays.size() == 1) return rays[0].medium->sample_voxel(rays[0].voxel_ray.at(t));
    MediumSample sum;
    RGB sigma_s(0.0f);
    for (const MediumRay &mr : rays) {
        MediumSample s = mr.medium->sample_voxel(mr.voxel_ray.at(t));
        sum.sigma_t += s.sigma_t;
        sigma_s += s.albedo * s.sigma_t;
    }
    for (int c = 0; c < 3; ++c) sum.albedo[c] = sum.sigma_t[c] > 0.0f ? sigma_s[c] / sum.sigma_t[c] : 0.0f;
    return sum;
}

Vec3f Scene::media_normal(const Vec3f &p_world, const Vec3f &toward) const {
    Vec3f g(0.0f);
    // No bounds test: a depth taken at a step's start may sit a hair outside the box it enters, and
    // the differences reach into it from there (lookups outside the grid are zero).
    for (const GridMedium *m : active_media_)
        g += m->sigma_t_gradient_world(m->voxel_from_world().apply_point(p_world));
    float len = length(g);
    if (!(len > 1e-12f)) return Vec3f(0.0f);
    Vec3f n = g * (-1.0f / len);  // out of the denser side
    return dot(n, toward) < 0.0f ? -n : n;
}

RGB Scene::medium_transmittance(const Vec3f &p0, const Vec3f &p1, float step, float jitter,
                                float min_transmittance, size_t *steps_taken, float optical_step,
                                float roulette_u) const {
    if (active_media_.empty()) return RGB(1.0f);
    thread_local std::vector<MediumRay> rays;
    thread_local std::vector<MajorantPiece> pieces;
    Ray ray{p0, p1 - p0};  // t in [0, 1]
    float length_world = length(ray.d);
    if (!(length_world > 0.0f)) return RGB(1.0f);
    medium_rays(ray, rays);
    if (rays.empty()) return RGB(1.0f);
    // March the pieces of constant majorant only (empty space is skipped), with steps no longer than
    // `step` and, where the medium may be dense, no thicker than `optical_step` of the majorant: the
    // Jensen bias of exp(-sum) over a jittered march shrinks with the optical depth of a step, so
    // thin dense layers get fine steps and faint regions coarse ones.
    majorant_pieces(rays, 0.0f, 1.0f, pieces);
    RGB tau(0.0f);  // optical depth per channel
    size_t steps = 0;
    const float tau_max = -std::log(std::max(min_transmittance, 1e-30f));
    // Russian roulette once the ray is nearly dark (optical depth kRouletteTau: T < 2%): a share
    // kSurvive goes on (weighted up), the rest stop. Unbiased, and dense media end early.
    constexpr float kRouletteTau = 4.0f, kSurvive = 0.5f;
    float weight = 1.0f;
    bool rouletted = roulette_u < 0.0f;
    for (const MajorantPiece &piece : pieces) {
        float seg_len = (piece.t1 - piece.t0) * length_world;
        int n = march_steps(seg_len, step, piece.sigma_maj, optical_step);
        float dt = (piece.t1 - piece.t0) / float(n);
        float dl = seg_len / float(n);
        for (int k = 0; k < n; ++k) {
            float t = piece.t0 + (float(k) + jitter) * dt;
            tau += sample_media(rays, t).sigma_t * dl;
            ++steps;
            if (!rouletted && min_component(tau) > kRouletteTau) {
                rouletted = true;
                if (roulette_u >= kSurvive) {
                    if (steps_taken) *steps_taken += steps;
                    return RGB(0.0f);
                }
                weight = 1.0f / kSurvive;
            }
            if (min_component(tau) > tau_max) {
                if (steps_taken) *steps_taken += steps;
                return RGB(0.0f);
            }
        }
    }
    if (steps_taken) *steps_taken += steps;
    return exp(-tau) * weight;
}

}  // namespace lvox
