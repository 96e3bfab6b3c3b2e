// Bindings for rendering: the integrator registry and the render loop that waits with the
// interpreter lock released, polling for progress, cancellation and Ctrl-C.
#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <system_error>
#include <thread>

#include "common.h"
#include "integrator_registry.h"
#include "lvox/integrators/direct.h"
#include "lvox/integrators/path.h"
#include "lvox/integrators/pcb.h"
#include "lvox/render.h"

namespace lvox::bindings {

namespace {

// One setting of an integrator: its default and how to store a Python value into the struct.
template <typename S>
struct SettingField {
    // Functions, not py::objects: this table is static and outlives the interpreter.
    std::function<py::object()> default_value;
    std::function<void(S &, py::handle)> set;
    const char *doc;
};

template <typename S, typename T>
SettingField<S> field(T S::*member, const char *doc) {
    return {[member]() { S defaults; return py::cast(defaults.*member); },
            [member](S &s, py::handle v) { s.*member = v.cast<T>(); }, doc};
}

template <typename S>
using FieldTable = std::map<std::string, SettingField<S>>;

// Shadow rays are the same in `direct` and `pcb`/`pcbex`: one description for both tables.
constexpr const char *kShadowStepDoc = "longest shadow-ray march step [voxels] (march only)";
constexpr const char *kShadowOpticalStepDoc =
    "march: largest optical depth of the majorant per step (0: by length only); 0.5 keeps its Jensen bias under 1%";
constexpr const char *kShadowEstimatorDoc =
    "shadow rays through media: 'march' in optical-depth steps over the majorant grid (the default: unbiased on thin "
    "dense bone to 0.2%, smooth, and no cost in empty space) or 'ratio' tracking (unbiased, noisier)";

const FieldTable<DirectSettings> &direct_fields() {
    static const FieldTable<DirectSettings> fields = {
        {"spp", field(&DirectSettings::spp, "camera samples per pixel")},
        {"light_samples", field(&DirectSettings::light_samples, "area-light samples per shading point")},
        {"step_size", field(&DirectSettings::step_size, "camera-ray marching step [voxels]")},
        {"shadow_step_size", field(&DirectSettings::shadow_step_size, kShadowStepDoc)},
        {"shadow_optical_step", field(&DirectSettings::shadow_optical_step, kShadowOpticalStepDoc)},
        {"shadow_estimator", field(&DirectSettings::shadow_estimator, kShadowEstimatorDoc)},
        {"min_transmittance", field(&DirectSettings::min_transmittance, "Russian roulette threshold of the march")},
    };
    return fields;
}

const FieldTable<PathSettings> &path_fields() {
    static const FieldTable<PathSettings> fields = {
        {"spp", field(&PathSettings::spp, "total samples per pixel")},
        {"pass_spp", field(&PathSettings::pass_spp, "samples per pixel in each progressive pass")},
        {"time_budget", field(&PathSettings::time_budget, "seconds after which no new pass starts (0: none)")},
        {"max_depth", field(&PathSettings::max_depth,
                            "scattering events per path: 1 direct light, 2 direct + one bounce (PCB), -1 unlimited")},
        {"rr_depth", field(&PathSettings::rr_depth, "scattering events before Russian roulette starts")},
        {"light_samples", field(&PathSettings::light_samples, "area-light samples per scattering vertex")},
    };
    return fields;
}

const FieldTable<PcbSettings> &pcb_fields() {
    using P = PcbSettings;
    static const FieldTable<PcbSettings> fields = {
        {"spp", field(&P::spp, "camera samples per pixel")},
        {"pass_spp", field(&P::pass_spp, "camera samples per pixel in each progressive pass")},
        {"time_budget", field(&P::time_budget, "seconds after which no new pass starts (0: none)")},
        {"gather_samples", field(&P::gather_samples, "stratified hemisphere rays cast into the cloud per surface hit")},
        {"gather_spacing", field(&P::gather_spacing,
                                 "gather once per this many pixels per axis, interpolated on the surface between (1: every pixel; "
                                 "0: one per 120 film rows, up to 4)")},
        {"gather_refine", field(&P::gather_refine,
                                "error-driven gather placement: interpolate a corner between coarse ones that agree "
                                "within this fraction of their light; 0: gather every corner")},
        {"volume_gather_samples", field(&P::volume_gather_samples, "sphere rays per march step in media (pcbex)")},
        {"cluster_cut", field(&P::cluster_cut,
                              "octree nodes under this fraction of one gather ray's solid angle are used whole; 0: never")},
        {"near_field", field(&P::near_field, "gather rays trace the triangles exactly for this many surfel radii")},
        {"thesis_eq41", field(&P::thesis_eq41, "the thesis' estimator (K_vol + Tr K_amb/(atten t^2)) N.w instead of the consistent one")},
        {"thesis_attenuation", field(&P::thesis_attenuation, "the thesis' atten factor (thesis_eq41 only)")},
        {"volume_direct", field(&P::volume_direct, "direct light in media: 'shadow' rays or the lvoxel 'cache' (pcbex)")},
        {"volume_indirect", field(&P::volume_indirect,
                                  "indirect light in media: 'gather' at each march step (the thesis) or the lazily gathered lvoxel 'cache' (pcbex)")},
        {"step_size", field(&P::step_size, "camera-ray marching step [voxels]")},
        {"shadow_step_size", field(&P::shadow_step_size, kShadowStepDoc)},
        {"shadow_optical_step", field(&P::shadow_optical_step, kShadowOpticalStepDoc)},
        {"shadow_estimator", field(&P::shadow_estimator, kShadowEstimatorDoc)},
        {"light_samples", field(&P::light_samples, "area-light samples per camera hit")},
        {"volume_light_threshold", field(&P::volume_light_threshold,
                                         "march steps weighing less than this are lit with probability weight / "
                                         "threshold (unbiased Russian roulette)")},
        {"min_transmittance", field(&P::min_transmittance, "rays end (with Russian roulette) below this transmittance")},
        {"surfel_sampler", field(&P::surfel_sampler, "'uniform' (view-independent, on triangles) or 'view' (the thesis' sampling camera)")},
        {"surfel_radius", field(&P::surfel_radius, "wanted surfel radius [world units]; 0: 0.4% of the scene radius")},
        {"screen_footprint", field(&P::screen_footprint, "uniform sampler: radius follows this many pixels' footprint (0: off)")},
        {"view_pullback", field(&P::view_pullback, "view sampler: sampling camera moved back [scene radii]")},
        {"view_fov", field(&P::view_fov, "view sampler: smallest field of view [degrees]")},
        {"view_rate", field(&P::view_rate, "view sampler: rays per pixel per axis")},
        {"surfel_light_samples", field(&P::surfel_light_samples, "area-light samples per surfel side")},
        {"lvoxel_size", field(&P::lvoxel_size, "largest lvoxel edge [voxels]")},
        {"lvoxel_min_size", field(&P::lvoxel_min_size, "smallest lvoxel edge of the adaptive split [voxels]")},
        {"lvoxel_adaptive", field(&P::lvoxel_adaptive, "split lvoxels where the optical depth varies (false: fixed grid)")},
        {"lvoxel_samples", field(&P::lvoxel_samples, "sub-samples averaged per lvoxel")},
        {"lvoxel_split", field(&P::lvoxel_split, "split while sigma_t may vary by more than this optical depth across an lvoxel")},
        {"lvoxel_max_optical_size", field(&P::lvoxel_max_optical_size, "split lvoxels optically thicker than this; those still thicker at "
                                   "lvoxel_min_size are gathered per step, not cached (their centre is self-shadowed)")},
        {"lvoxel_light_samples", field(&P::lvoxel_light_samples, "area-light samples when caching an lvoxel's light")},
    };
    return fields;
}

template <typename S>
std::string join_keys(const FieldTable<S> &fields) {
    std::string out;
    for (const auto &kv : fields) out += (out.empty() ? "" : ", ") + kv.first;
    return out;
}

// Fills a settings struct from a dict, naming the integrator and setting in every error.
template <typename S>
S parse_settings(const std::string &name, const FieldTable<S> &fields, const py::dict &settings) {
    S s;
    for (auto item : settings) {
        std::string key = py::str(item.first);
        auto it = fields.find(key);
        if (it == fields.end())
            throw py::value_error("integrator '" + name + "' has no setting '" + key + "'; its settings are: " +
                                  join_keys(fields));
        try {
            it->second.set(s, item.second);
        } catch (const py::cast_error &) {
            throw py::value_error("setting '" + key + "' of integrator '" + name + "' got " +
                                  std::string(py::repr(item.second)) + ", of the wrong type");
        }
    }
    return s;
}

const char *kAvailable = "direct, mc, pcb, pcbex";

}  // namespace

std::shared_ptr<Integrator> make_integrator(const std::string &name, const py::dict &settings) {
    try {
        if (name == "direct") return std::make_shared<DirectIntegrator>(parse_settings(name, direct_fields(), settings));
        if (name == "mc") return std::make_shared<PathIntegrator>(parse_settings(name, path_fields(), settings));
        if (name == "pcb" || name == "pcbex")
            return std::make_shared<PcbIntegrator>(parse_settings(name, pcb_fields(), settings), name == "pcbex");
    } catch (const std::invalid_argument &e) {
        throw py::value_error("integrator '" + name + "': " + e.what());
    }
    throw py::value_error("unknown integrator '" + name + "'; available: " + kAvailable);
}

namespace {

template <typename S>
py::dict describe_fields(const FieldTable<S> &fields) {
    py::dict d;
    for (const auto &kv : fields) d[py::str(kv.first)] = py::make_tuple(kv.second.default_value(), kv.second.doc);
    return d;
}

py::dict film_to_dict(Film &film) {
    py::ssize_t h = film.height, w = film.width;
    py::dict out;
    out["image"] = vector_to_array(std::move(film.rgb), {h, w, 3});
    out["albedo"] = vector_to_array(std::move(film.albedo), {h, w, 3});
    out["normal"] = vector_to_array(std::move(film.normal), {h, w, 3});
    out["emission"] = vector_to_array(std::move(film.emission), {h, w, 3});
    out["depth"] = vector_to_array(std::move(film.depth), {h, w});
    out["alpha"] = vector_to_array(std::move(film.alpha), {h, w});
    out["variance"] = vector_to_array(std::move(film.variance), {h, w, 3});
    return out;
}

py::dict stats_to_dict(const RenderStats &st) {
    py::dict d;
    py::dict phases;
    for (const auto &p : st.phase_seconds) phases[py::str(p.first)] = p.second;
    d["phase_seconds"] = phases;
    d["camera_rays"] = st.counters.camera_rays;
    d["bounce_rays"] = st.counters.bounce_rays;
    d["passes"] = st.passes;
    d["spp"] = st.spp;
    d["shadow_rays"] = st.counters.shadow_rays;
    d["medium_steps"] = st.counters.medium_steps;
    d["shadow_medium_steps"] = st.counters.shadow_medium_steps;
    d["samples"] = st.samples;
    d["cloud_rays"] = st.counters.cloud_rays;
    d["cloud_cluster_hits"] = st.counters.cloud_cluster_hits;
    d["cloud_leaf_hits"] = st.counters.cloud_leaf_hits;
    d["near_field_rays"] = st.counters.near_field_rays;
    d["gather_fallbacks"] = st.counters.gather_fallbacks;
    py::dict integ;
    for (const auto &p : st.integrator) integ[py::str(p.first)] = p.second;
    d["integrator"] = integ;
    d["threads"] = st.threads;
    d["cancelled"] = st.cancelled;
    return d;
}

// Every render in progress, so that interpreter exit can stop them before Python tears down the
// threads that wait on them (a render thread that outlives the interpreter would abort the process).
std::mutex g_jobs_mutex;
std::set<RenderJob *> g_jobs;

struct JobRegistration {
    RenderJob *job;
    explicit JobRegistration(RenderJob *j) : job(j) {
        std::lock_guard<std::mutex> lock(g_jobs_mutex);
        g_jobs.insert(job);
    }
    ~JobRegistration() {
        std::lock_guard<std::mutex> lock(g_jobs_mutex);
        g_jobs.erase(job);
    }
};

void cancel_all_renders_at_exit() {
    {
        std::lock_guard<std::mutex> lock(g_jobs_mutex);
        for (RenderJob *job : g_jobs) job->cancel();
    }
    // Let the render calls see the cancellation and return (they need the GIL to do so).
    py::gil_scoped_release release;
    for (int i = 0; i < 5000; ++i) {
        {
            std::lock_guard<std::mutex> lock(g_jobs_mutex);
            if (g_jobs.empty()) return;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
}

py::dict render(std::shared_ptr<const Scene> scene, const std::string &integrator_name, const py::dict &settings,
                int width, int height, uint64_t seed, int threads, int tile_size, py::object progress,
                py::object cancel, double poll_seconds, py::object preview, double memory_limit) {
    if (!scene->built()) throw py::value_error("build() the scene before rendering");
    if (!(poll_seconds > 0.0 && poll_seconds <= 60.0)) throw py::value_error("poll_seconds must be in (0, 60]");
    auto integrator = make_integrator(integrator_name, settings);
    RenderOptions options;
    options.width = width;
    options.height = height;
    options.seed = seed;
    options.threads = threads;
    options.tile_size = tile_size;
    options.keep_preview = !preview.is_none();
    if (!(memory_limit >= 0.0 && memory_limit < 1e18)) throw py::value_error("memory_limit must be in [0, 1e18) bytes");
    options.memory_budget = size_t(memory_limit);
    std::unique_ptr<RenderJob> job;
    try {
        job = std::make_unique<RenderJob>(scene, integrator, options);
    } catch (const std::invalid_argument &e) {
        throw py::value_error(e.what());
    }
    JobRegistration registration(job.get());
    try {
        py::gil_scoped_release release;
        job->start();
    } catch (const std::system_error &e) {
        throw std::runtime_error(std::string("could not start ") + std::to_string(options.threads) +
                                 " render threads: " + e.what());
    }
    auto poll = std::chrono::milliseconds(std::max(1, int(poll_seconds * 1000.0)));
    int previewed = 0;  // passes the caller has seen
    auto stop_and_join = [&]() {
        job->cancel();
        py::gil_scoped_release release;
        job->join();
    };
    while (true) {
        bool done;
        {
            py::gil_scoped_release release;
            done = job->wait_for(poll);
        }
        // Ctrl-C: stop the workers, then let KeyboardInterrupt propagate.
        if (PyErr_CheckSignals() != 0) {
            stop_and_join();
            throw py::error_already_set();
        }
        try {
            if (!cancel.is_none() && cancel.attr("is_set")().cast<bool>()) job->cancel();
            // A pass finished since the last poll: hand its image to the caller (not after the last
            // pass: the finished render is the result itself).
            if (!preview.is_none() && !done && job->preview_passes() > previewed) {
                previewed = job->preview_passes();
                RenderJob::Preview images = job->preview();
                if (!images.rgb.empty()) {
                    const std::vector<py::ssize_t> shape{py::ssize_t(height), py::ssize_t(width), 3};
                    py::dict guides;
                    guides["albedo"] = vector_to_array(std::move(images.albedo), shape);
                    guides["normal"] = vector_to_array(std::move(images.normal), shape);
                    guides["emission"] = vector_to_array(std::move(images.emission), shape);
                    preview(vector_to_array(std::move(images.rgb), shape), previewed, guides);
                }
            }
            if (!progress.is_none() && !job->cancelled()) {
                py::object keep_going = progress(job->progress());
                // Any false value (False, 0, ...) cancels; None keeps going.
                if (!keep_going.is_none()) {
                    int truth = PyObject_IsTrue(keep_going.ptr());
                    if (truth < 0) throw py::error_already_set();
                    if (truth == 0) job->cancel();
                }
            }
        } catch (...) {
            stop_and_join();
            throw;
        }
        // Once cancelled, stop polling and wait for the workers to finish their current rows.
        if (done || job->cancelled()) break;
    }
    {
        py::gil_scoped_release release;
        job->join();
    }
    py::dict out = film_to_dict(job->film());
    out["stats"] = stats_to_dict(job->stats());
    return out;
}

}  // namespace

void bind_render(py::module_ &m) {
    m.def("available_integrators", []() { return std::vector<std::string>{"direct", "mc", "pcb", "pcbex"}; },
          "Names of the integrators this build provides.");
    m.def(
        "integrator_settings",
        [](const std::string &name) {
            if (name == "direct") return describe_fields(direct_fields());
            if (name == "mc") return describe_fields(path_fields());
            if (name == "pcb" || name == "pcbex") return describe_fields(pcb_fields());
            throw py::value_error("unknown integrator '" + name + "'; available: " + kAvailable);
        },
        py::arg("name"), "Settings of an integrator: name -> (default, description).");
    m.def(
        "validate_settings",
        [](const std::string &name, const py::dict &settings) { make_integrator(name, settings); },
        py::arg("name"), py::arg("settings"), "Raises ValueError when a setting is unknown, mistyped or out of range.");
    py::register_exception<MemoryBudgetError>(m, "MemoryBudgetError", PyExc_MemoryError);
    m.def("clear_point_cloud_cache", &clear_point_cloud_cache,
          "Drops the point cloud kept for the next pcb/pcbex render of the same scene content and settings.");
    m.def("point_cloud_cache_bytes", &point_cloud_cache_bytes, "Bytes held by the point-cloud cache.");
    py::module_::import("atexit").attr("register")(py::cpp_function(&cancel_all_renders_at_exit));
    m.def("render", &render, py::arg("scene").none(false), py::arg("integrator"), py::arg("settings"), py::arg("width"),
          py::arg("height"), py::arg("seed") = 0, py::arg("threads") = 0, py::arg("tile_size") = 16,
          py::arg("progress") = py::none(), py::arg("cancel") = py::none(), py::arg("poll_seconds") = 0.1,
          py::arg("preview") = py::none(), py::arg("memory_limit") = 0.0,
          "Renders a built scene; returns image, AOVs and stats. memory_limit (bytes, 0: none) bounds the point cloud: "
          "above it MemoryBudgetError (a MemoryError) is raised before the allocation. Releases the GIL while rendering; "
          "progress(fraction) returning False, cancel.is_set(), or Ctrl-C stop it promptly; "
          "preview(image, passes, guides) receives the image after each progressive pass but the last, with its "
          "albedo and normal guides and its directly seen emission.");
}

}  // namespace lvox::bindings
