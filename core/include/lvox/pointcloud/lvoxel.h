// Lvoxels: boxes of participating medium in the point cloud (the thesis' "light voxels"), with
// their averaged extinction and scattering and the direct light they scatter, cached once.
//
// Unlike the thesis' spheres, lvoxels are axis-aligned boxes that tile the volume without overlap,
// so a ray's attenuation is exp(-sigma_t * chord) with the exact chord through each box, and a slab
// of them transmits exactly exp(-sigma_t d). Their size adapts: a box splits into eight while the
// optical depth across it may vary by more than a threshold (thin dense shells end at the finest
// size), so homogeneous and faint regions get few large lvoxels and empty space gets none.
#pragma once

#include <vector>

#include "lvox/integrator.h"
#include "lvox/integrators/direct.h"

namespace lvox {

struct Lvoxel {
    Vec3f center;
    float half = 0;     // half the box edge [world units]
    RGB sigma_t{0.0f};  // mean extinction over the box [1/world unit]
    RGB sigma_s{0.0f};  // mean scattering coefficient
    // Cached direct in-scattered radiance, integral of phase * L_direct (isotropic): at the centre, or in
    // a box optically thicker than max_optical_size (with 8 or more sub-samples) the extinction-weighted
    // mean of its eight octants' centres'.
    RGB S{0.0f};

    Bounds3f box() const { return {center - Vec3f(half), center + Vec3f(half)}; }
    // Radiance scattered toward a ray's origin over a chord of length l through the box (before
    // the attenuation of what lies in front), and the box's transmittance over that chord.
    void chord(float l, RGB &emitted, RGB &tr) const {
        for (int c = 0; c < 3; ++c) {
            float tau = sigma_t[c] * l;
            float one_minus = -std::expm1(-tau);
            tr[c] = 1.0f - one_minus;
            // sigma_s S (1 - e^-tau) / sigma_t, with its limit sigma_s S l for vanishing sigma_t.
            emitted[c] = sigma_t[c] > 1e-12f ? sigma_s[c] * S[c] * one_minus / sigma_t[c] : sigma_s[c] * S[c] * l;
        }
    }
};

// An lvoxel's bytes in a point cloud: itself, its share of the octree (its 32-byte leaf item included), its
// cached indirect light, group and origin.
constexpr size_t kLvoxelCloudBytes = 3 * sizeof(Lvoxel) + 28 + 32;

// Where an lvoxel came from: its top-level cell and the octants of the sampler's descent to it (the
// depth in the low 4 bits, then 3 bits per level), from which its box and sub-samples can be redrawn.
struct LvoxelOrigin {
    uint32_t cell = 0;
    uint32_t path = 0;
};

// The film's footprint rule: no lvoxel need be finer than a few pixels of the film where the camera can
// come nearest to it while it orbits its look-at point (the app's camera, a turntable), so that an orbit
// keeps the cloud. The nearest the camera (on the sphere of `radius` about `pivot`) comes to a box whose
// distances from the pivot span [d_min, d_max] is max(0, radius - d_max, d_min - radius): the medium near
// the pivot is seen from afar even when the scan reaches toward the camera.
struct LvoxelFootprint {
    Vec3f pivot{0.0f};      // the camera's look-at point
    float radius = 0.0f;    // the camera's distance to it, rounded down to an eighth of an octave (a small dolly keeps it)
    float slope = 0.0f;     // the edge allowed per unit of that distance: pixels x a pixel's angle (0: the rule is off)
    float top_edge = 0.0f;  // the coarsest edge allowed over the majorant blocks that may hold medium, rounded
                            // down to a half-octave: the top cells grow to it (0: none)
    float min_edge = 0.0f;  // the finest edge allowed over those blocks

    // The edge allowed over a world box: slope x the nearest the camera comes to it (0: it may reach the box).
    float edge(const Bounds3f &box) const;
};

struct LvoxelSettings {
    float size = 4.0f;        // largest lvoxel edge [voxel-volume edges of the finest medium], or the footprint's edge where larger
    float min_size = 1.0f;    // smallest edge the adaptive split reaches [voxels]
    bool adaptive = true;     // false: no split by content, a grid of `size` (the thesis; or the footprint's edge where larger)
    int samples = 16;         // sub-samples of sigma_a, sigma_s averaged per lvoxel
    float split_threshold = 1.0f;   // split while sigma_t may vary by more than this optical depth across the box
    float max_optical_size = 2.0f;  // split boxes optically thicker than this (their light would not be uniform)
    int light_samples = 4;    // area-light samples when caching the direct light
    LvoxelFootprint footprint;  // how fine the film can show the lvoxels (off by default)
    // Validated as pcbex's settings (pcb_settings_table in pcb.cpp), where their ranges are declared.
};

struct LvoxelStats {
    size_t occupied_voxels = 0;  // voxels of the media with sigma_t > 0 (what the cloud models)
    size_t cells_visited = 0;
    size_t buried = 0;  // lvoxels kept whole, not split, because dense medium all around hides them
};

// The edge lvoxel sizes count in [world units]: that of a cube of one voxel's volume of the finest
// medium (at size 1 an lvoxel holds one voxel even where voxels are not cubes).
float lvoxel_unit(const Scene &scene);

// The edge of the top-level cells the sampler splits [world units]: lvoxel_size voxels, or the
// footprint's top edge where that is larger (a cell finer than the film can show would stay unsplit, and
// the footprint rule would not thin the cloud out).
float lvoxel_cell_edge(const Scene &scene, const LvoxelSettings &settings);

// The footprint rule for this camera and film: `pixels` pixels of a film `film_height` high (off for 0
// pixels, a scene without media, or a camera at its look-at point). Lvoxels finer than a pixel cannot show.
LvoxelFootprint lvoxel_footprint(const Scene &scene, int film_height, float pixels);

// The top-level cells over the media's bounds (lvoxel_cell_edge, x fastest), and where the footprint rule
// splits them further before the sampler's own rule starts: a cell that may hold medium and is more than
// 2^(1/4) times coarser than both lvoxel_size and the footprint's edge over it splits into its octants,
// however uniform. The cells where that stops are the "group cells", whose optically thin lvoxels share
// one indirect gather. None without media.
class LvoxelCells {
  public:
    LvoxelCells() = default;
    LvoxelCells(const Scene &scene, const LvoxelSettings &settings);
    float edge() const { return edge_; }
    size_t count() const { return size_t(nx_) * ny_ * nz_; }
    Bounds3f box(size_t cell) const;
    bool must_split(const Bounds3f &box) const;
    // The edge of the group cell holding p, a point inside one of its lvoxels (0 when there are no cells).
    float group_edge_at(const Vec3f &p) const;

  private:
    Bounds3f domain_;
    float edge_ = 0.0f, size_edge_ = 0.0f;
    int nx_ = 0, ny_ = 0, nz_ = 0;
    LvoxelFootprint footprint_;
};

// Samples the scene's media into lvoxels and caches their direct light. Deterministic for a seed.
// `indirect_group`, when given, gets for each lvoxel the one whose gathered indirect light it shares:
// the lvoxels of a group cell (LvoxelCells) that is optically thin as a whole (max sigma_t x edge
// <= max_optical_size) share the gather of the one nearest the cell's centre (there indirect light
// varies over more than the cell, and 1-voxel lvoxels gathering each for itself spent half the demo's
// render time); in thicker cells, where it falls off within a few voxels, every lvoxel is its own.
// `origins`, when given, gets where each lvoxel came from (left empty when an lvoxel lies deeper than
// an origin can say; then a recolour is not possible).
std::vector<Lvoxel> sample_lvoxels(const Scene &scene, const LvoxelSettings &settings, const DirectSettings &direct,
                                   const PreprocessContext &ctx, LvoxelStats *stats = nullptr,
                                   std::vector<uint32_t> *indirect_group = nullptr,
                                   std::vector<LvoxelOrigin> *origins = nullptr);

// After a change of the media's albedo alone (Scene::extinction_hash unchanged): re-derives each
// lvoxel's sigma_s from the same sub-samples the sampler drew, so the lvoxels equal those a fresh
// sampling of the recoloured scene (same settings and seed) makes, bit for bit; their boxes, sigma_t
// and cached direct light S stay (none of them depends on the albedo). Returns false, leaving the
// lvoxels half done, when the origins do not fit them (the caller samples afresh).
bool recolour_lvoxels(const Scene &scene, const LvoxelSettings &settings, const PreprocessContext &ctx,
                      const std::vector<LvoxelOrigin> &origins, std::vector<Lvoxel> &lvoxels);

}  // namespace lvox
