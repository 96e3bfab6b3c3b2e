// Bindings for rendering: the integrator registry (walked, never listed) and the render loop that waits with the
// interpreter lock released, polling for progress, cancellation and Ctrl-C.
#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <system_error>
#include <thread>

#include "common.h"
#include "released_gil.h"
#include "make_integrator.h"
#include "lvox/integrator_registry.h"
#include "lvox/integrators/pcb.h"
#include "lvox/render.h"

namespace lvox::bindings {

namespace {

// A Python value as a setting value: bool before int (a bool is an int in Python), ints beyond 64 bits
// as floats (the range check then names them); anything else is an error naming the setting.
SettingValue to_setting_value(const std::string &integrator, const std::string &key, py::handle v) {
    if (py::isinstance<py::bool_>(v)) return v.cast<bool>();
    if (py::isinstance<py::int_>(v)) {
        try {
            return v.cast<int64_t>();
        } catch (const py::cast_error &) {
            return v.cast<double>();
        }
    }
    if (py::isinstance<py::float_>(v)) return v.cast<double>();
    if (py::isinstance<py::str>(v)) return v.cast<std::string>();
    throw py::value_error("setting '" + key + "' of integrator '" + integrator + "' got " + std::string(py::repr(v)) +
                          ", of the wrong type");
}

SettingValues to_setting_values(const std::string &integrator, const py::dict &settings) {
    SettingValues out;
    for (auto item : settings) {
        std::string key = py::str(item.first);
        out[key] = to_setting_value(integrator, key, item.second);
    }
    return out;
}

py::object to_python(const SettingValue &v) {
    return std::visit([](const auto &x) -> py::object { return py::cast(x); }, v);
}

py::object range_bound(const SettingSpec &spec, double bound) {
    if (spec.type == SettingType::Int && std::isfinite(bound)) return py::int_(int64_t(bound));
    return py::float_(bound);
}

// {setting: {default, doc, type, choices, range, range_open}}, in the table's order.
py::dict describe(const IntegratorInfo &info) {
    py::dict out;
    for (const SettingSpec &spec : info.settings) {
        py::dict d;
        d["default"] = to_python(spec.default_value);
        d["doc"] = spec.doc;
        d["type"] = setting_type_name(spec.type);
        d["choices"] = spec.choices.empty() ? py::object(py::none()) : py::object(py::cast(spec.choices));
        d["range"] = spec.has_range ? py::object(py::make_tuple(range_bound(spec, spec.range.min), range_bound(spec, spec.range.max)))
                                    : py::object(py::none());
        d["range_open"] = spec.has_range ? py::object(py::make_tuple(spec.range.min_open, spec.range.max_open))
                                         : py::object(py::none());
        out[py::str(spec.name)] = d;
    }
    return out;
}

}  // namespace

std::shared_ptr<Integrator> make_integrator(const std::string &name, const py::dict &settings) {
    integrator_info(name);  // an unknown name first, before its settings are read
    return lvox::make_integrator(name, to_setting_values(name, settings));
}

namespace {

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
// threads that wait on them (see released_gil.h).
std::mutex g_jobs_mutex;
std::set<RenderJob *> g_jobs;

struct JobRegistration {
    RenderJob *job;
    explicit JobRegistration(RenderJob *j) : job(j) {
        std::lock_guard<std::mutex> lock(g_jobs_mutex);
        g_jobs.insert(job);
        if (g_exiting.load()) job->cancel();  // started during interpreter exit: ends at once
    }
    ~JobRegistration() {
        std::lock_guard<std::mutex> lock(g_jobs_mutex);
        g_jobs.erase(job);
    }
};

void cancel_all_renders_at_exit() {
    // Cancel the renders and let every open release of the lock close (the threads need the lock to
    // return, so it is let go between checks, which are made holding it); then no call releases it again.
    for (int i = 0; i < 5000; ++i) {
        {
            std::lock_guard<std::mutex> lock(g_jobs_mutex);
            for (RenderJob *job : g_jobs) job->cancel();
        }
        if (g_open_releases.load() == 0) break;
        py::gil_scoped_release release;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    g_exiting.store(true);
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
        ReleasedGil release;
        job->start();
    } catch (const std::system_error &e) {
        throw std::runtime_error(std::string("could not start ") + std::to_string(options.threads) +
                                 " render threads: " + e.what());
    }
    auto poll = std::chrono::milliseconds(std::max(1, int(poll_seconds * 1000.0)));
    int previewed = 0;  // passes the caller has seen
    auto stop_and_join = [&]() {
        job->cancel();
        ReleasedGil release;
        job->join();
    };
    while (true) {
        bool done;
        {
            ReleasedGil release;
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
        ReleasedGil release;
        job->join();
    }
    py::dict out = film_to_dict(job->film());
    out["stats"] = stats_to_dict(job->stats());
    return out;
}

}  // namespace

void bind_render(py::module_ &m) {
    m.def(
        "available_integrators",
        []() {
            std::vector<std::string> names;
            for (const IntegratorInfo &info : integrator_registry()) names.push_back(info.name);
            return names;
        },
        "Names of the integrators this build provides, in the registry's order.");
    m.attr("MAX_FILM_SIZE") = kMaxFilmSize;
    m.attr("MAX_THREADS") = kMaxThreads;
    m.def(
        "point_cloud_integrators",
        []() {
            std::vector<std::string> names;
            for (const IntegratorInfo &info : integrator_registry())
                if (info.point_cloud) names.push_back(info.name);
            return names;
        },
        "Names of the integrators whose preprocessing builds a point cloud.");
    m.def(
        "integrator_doc", [](const std::string &name) { return integrator_info(name).doc; }, py::arg("name"),
        "One line on what an integrator computes.");
    m.def(
        "integrator_settings", [](const std::string &name) { return describe(integrator_info(name)); },
        py::arg("name"),
        "Settings of an integrator: name -> {default, doc, type, choices, range, range_open}, in declaration order.");
    m.def(
        "validate_settings",
        [](const std::string &name, const py::dict &settings) {
            integrator_info(name);
            py::dict out;
            for (const auto &kv : validate_integrator_settings(name, to_setting_values(name, settings)))
                out[py::str(kv.first)] = to_python(kv.second);
            return out;
        },
        py::arg("name"), py::arg("settings"),
        "Checks names, types, ranges and choices without building the integrator; returns the settings coerced to "
        "their types (4.0 -> 4 for an int). Raises ValueError naming the integrator and the setting.");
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
