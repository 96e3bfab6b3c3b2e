#include "lvox/render.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace lvox {

RenderJob::RenderJob(std::shared_ptr<const Scene> scene, std::shared_ptr<Integrator> integrator,
                     const RenderOptions &options)
    : scene_(std::move(scene)), integrator_(std::move(integrator)), options_(options) {
    if (!scene_ || !scene_->built()) throw std::invalid_argument("scene must be built before rendering");
    scene_->begin_render();
    struct EndRenderOnThrow {
        const Scene *scene;
        bool armed = true;
        ~EndRenderOnThrow() { if (armed) scene->end_render(); }
    } guard{scene_.get()};
    if (options_.width < 1 || options_.height < 1 || options_.width > kMaxFilmSize || options_.height > kMaxFilmSize)
        throw std::invalid_argument("film width and height must be in [1, " + std::to_string(kMaxFilmSize) + "]");
    if (options_.tile_size < 1) throw std::invalid_argument("tile_size must be >= 1");
    if (options_.threads < 0 || options_.threads > kMaxThreads)
        throw std::invalid_argument("threads must be in [0, " + std::to_string(kMaxThreads) + "]");
    if (options_.threads == 0) options_.threads = int(std::max(1u, std::thread::hardware_concurrency()));
    size_t n = size_t(options_.width) * options_.height;
    film_.width = options_.width;
    film_.height = options_.height;
    sum_L_.assign(3 * n, 0.0);
    sum_L2_.assign(3 * n, 0.0);
    sum_albedo_.assign(3 * n, 0.0f);
    sum_normal_.assign(3 * n, 0.0f);
    sum_emission_.assign(3 * n, 0.0f);
    sum_depth_.assign(n, 0.0f);
    sum_alpha_.assign(n, 0.0f);
    samples_.assign(n, 0);
    tiles_x_ = (options_.width + options_.tile_size - 1) / options_.tile_size;
    tiles_y_ = (options_.height + options_.tile_size - 1) / options_.tile_size;
    spp_ = integrator_->samples_per_pixel();
    pass_spp_ = std::clamp(integrator_->samples_per_pass(), 1, spp_);
    total_passes_ = (spp_ + pass_spp_ - 1) / pass_spp_;
    time_budget_ = integrator_->time_budget();
    guard.armed = false;  // the destructor ends the render from here on
}

RenderJob::~RenderJob() {
    cancel();
    for (auto &t : threads_)
        if (t.joinable()) t.join();
    scene_->end_render();
}

void RenderJob::start() {
    if (started_) throw std::logic_error("render job already started");
    started_ = true;
    stats_.threads = options_.threads;
    start_time_ = std::chrono::steady_clock::now();
    thread_counters_.assign(options_.threads, RayCounters{});
    {
        std::lock_guard<std::mutex> lock(barrier_mutex_);
        barrier_size_ = options_.threads;
    }
    workers_running_ = options_.threads;
    for (int i = 0; i < options_.threads; ++i) {
        try {
            threads_.emplace_back(&RenderJob::worker, this, i);
        } catch (...) {
            // The system refused a thread: shrink the barrier to the workers that exist, stop them,
            // and report the failure.
            std::lock_guard<std::mutex> lock(barrier_mutex_);
            workers_running_.fetch_sub(options_.threads - i);
            barrier_size_ = i;
            cancel_.store(true);
            if (barrier_waiting_ > 0 && barrier_waiting_ >= barrier_size_) {
                // Everyone who exists is already waiting: release them for good.
                barrier_waiting_ = 0;
                run_next_pass_ = false;
                ++barrier_generation_;
                barrier_cv_.notify_all();
            }
            throw;
        }
    }
}

bool RenderJob::end_of_pass() {
    std::unique_lock<std::mutex> lock(barrier_mutex_);
    uint64_t generation = barrier_generation_;
    if (++barrier_waiting_ >= barrier_size_) {
        // Last worker of this pass: count it and decide whether the next one starts.
        barrier_waiting_ = 0;
        if (!cancel_.load()) passes_done_.fetch_add(1);
        double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time_).count();
        if (time_budget_ > 0.0 && elapsed >= time_budget_) stop_after_pass_.store(true);
        run_next_pass_ = !cancel_.load() && !stop_after_pass_.load();
        // Every worker is here, so the sums are still: the one moment a pass's image is whole. The last
        // pass's image is the result, not a preview (a poll could otherwise see it before the join).
        if (options_.keep_preview && run_next_pass_ && passes_done_.load() < total_passes_) keep_preview();
        next_tile_.store(0);
        ++barrier_generation_;
        barrier_cv_.notify_all();
    } else {
        barrier_cv_.wait(lock, [&] { return barrier_generation_ != generation; });
    }
    return run_next_pass_;
}

void RenderJob::worker(int thread_index) {
    const int tiles = tiles_x_ * tiles_y_;
    // Counters live on this thread's stack while it works: neighbouring entries of a shared array
    // would share a cache line and ping-pong between cores on every medium step.
    RayCounters counters;
    if (thread_index == 0) {
        try {
            PreprocessContext ctx;
            ctx.width = options_.width;
            ctx.height = options_.height;
            ctx.seed = options_.seed;
            ctx.threads = options_.threads;
            ctx.cancel = &cancel_;
            ctx.memory_budget = options_.memory_budget;
            stats_.phase_seconds = integrator_->preprocess(*scene_, ctx);
            stats_.integrator = integrator_->statistics();
        } catch (...) {
            std::lock_guard<std::mutex> lock(mutex_);
            if (!error_) error_ = std::current_exception();
            cancel_.store(true);
        }
        std::lock_guard<std::mutex> lock(preprocess_mutex_);
        start_time_ = std::chrono::steady_clock::now();  // the render phase starts now
        preprocessed_ = true;
        preprocess_cv_.notify_all();
    } else {
        std::unique_lock<std::mutex> lock(preprocess_mutex_);
        preprocess_cv_.wait(lock, [&] { return preprocessed_; });
    }
    for (int pass = 0; pass < total_passes_; ++pass) {
        while (!cancel_.load(std::memory_order_relaxed)) {
            int tile = next_tile_.fetch_add(1);
            if (tile >= tiles) break;
            try {
                render_tile(tile, pass, counters);
            } catch (...) {
                std::lock_guard<std::mutex> lock(mutex_);
                if (!error_) error_ = std::current_exception();
                cancel_.store(true);
            }
            tiles_done_.fetch_add(1);
        }
        if (!end_of_pass()) break;
    }
    thread_counters_[thread_index] = counters;
    std::lock_guard<std::mutex> lock(done_mutex_);
    workers_running_.fetch_sub(1);
    done_cv_.notify_all();
}

void RenderJob::render_tile(int tile, int pass, RayCounters &counters) {
    const int ts = options_.tile_size;
    const int x0 = (tile % tiles_x_) * ts, y0 = (tile / tiles_x_) * ts;
    const int x1 = std::min(x0 + ts, options_.width), y1 = std::min(y0 + ts, options_.height);
    const int spp = std::min(pass_spp_, spp_ - pass * pass_spp_);
    const Scene &scene = *scene_;
    for (int y = y0; y < y1; ++y) {
        if (cancel_.load(std::memory_order_relaxed)) return;
        for (int x = x0; x < x1; ++x) {
            size_t pix = size_t(y) * options_.width + x;
            // One stream per pixel and pass: the image depends on the seed, never on threads.
            PCG32 rng = pixel_rng(options_.seed, pix, uint64_t(pass));
            double L[3] = {0, 0, 0}, L2[3] = {0, 0, 0};
            PixelSample acc;
            for (int s = 0; s < spp; ++s) {
                Ray ray = scene.camera().generate_ray(float(x) + rng.next_float(), float(y) + rng.next_float(),
                                                      options_.width, options_.height);
                PixelSample ps = integrator_->sample(scene, ray, rng, counters);
                // A non-finite sample is a bug upstream; drop it rather than poison the pixel.
                if (!is_finite(ps.L)) ps.L = RGB(0.0f);
                for (int c = 0; c < 3; ++c) {
                    L[c] += ps.L[c];
                    L2[c] += double(ps.L[c]) * ps.L[c];
                }
                acc.albedo += ps.albedo;
                acc.normal += ps.normal;
                if (is_finite(ps.emission)) acc.emission += ps.emission;
                acc.depth += ps.depth;
                acc.alpha += ps.alpha;
            }
            for (int c = 0; c < 3; ++c) {
                sum_L_[3 * pix + c] += L[c];
                sum_L2_[3 * pix + c] += L2[c];
                sum_albedo_[3 * pix + c] += acc.albedo[c];
                sum_normal_[3 * pix + c] += acc.normal[c];
                sum_emission_[3 * pix + c] += acc.emission[c];
            }
            sum_depth_[pix] += acc.depth;
            sum_alpha_[pix] += acc.alpha;
            samples_[pix] += spp;
        }
    }
}

bool RenderJob::wait_for(std::chrono::milliseconds timeout) {
    // Sleeps until the workers are done or the timeout passes: no busy polling that would steal
    // time slices from the workers.
    std::unique_lock<std::mutex> lock(done_mutex_);
    return done_cv_.wait_for(lock, timeout, [&] { return workers_running_.load() == 0; });
}

double RenderJob::progress() const {
    const int tiles = tiles_x_ * tiles_y_;
    double by_tiles = tiles > 0 ? double(tiles_done_.load()) / double(tiles * total_passes_) : 1.0;
    if (time_budget_ > 0.0 && started_) {
        std::chrono::steady_clock::time_point render_start;
        {
            std::lock_guard<std::mutex> lock(preprocess_mutex_);
            if (!preprocessed_) return 0.0;
            render_start = start_time_;
        }
        double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - render_start).count();
        by_tiles = std::max(by_tiles, std::min(1.0, elapsed / time_budget_));
    }
    if (workers_running_.load() == 0 && started_ && !cancel_.load()) return 1.0;
    return std::min(by_tiles, 1.0);
}

namespace {

// A pixel's mean normal, renormalized (zero stays zero): the film's and the preview's normal guide.
void store_unit_normal(const std::vector<float> &sum_normal, size_t pix, std::vector<float> &out) {
    Vec3f nrm(sum_normal[3 * pix], sum_normal[3 * pix + 1], sum_normal[3 * pix + 2]);
    float nl = length(nrm);
    if (nl > 0.0f) nrm = nrm / nl;
    out[3 * pix + 0] = nrm.x;
    out[3 * pix + 1] = nrm.y;
    out[3 * pix + 2] = nrm.z;
}

}  // namespace

void RenderJob::keep_preview() {
    const size_t n = samples_.size();
    Preview p;
    p.rgb.assign(3 * n, 0.0f);
    p.albedo.assign(3 * n, 0.0f);
    p.normal.assign(3 * n, 0.0f);
    p.emission.assign(3 * n, 0.0f);
    for (size_t pix = 0; pix < n; ++pix) {
        if (samples_[pix] == 0) continue;
        double inv = 1.0 / samples_[pix];
        for (int c = 0; c < 3; ++c) {
            p.rgb[3 * pix + c] = float(sum_L_[3 * pix + c] * inv);
            p.albedo[3 * pix + c] = float(sum_albedo_[3 * pix + c] * inv);
            p.emission[3 * pix + c] = float(sum_emission_[3 * pix + c] * inv);
        }
        store_unit_normal(sum_normal_, pix, p.normal);
    }
    std::lock_guard<std::mutex> lock(preview_mutex_);
    preview_ = std::move(p);
    preview_passes_.store(passes_done_.load());
}

RenderJob::Preview RenderJob::preview() const {
    std::lock_guard<std::mutex> lock(preview_mutex_);
    return preview_;
}

void RenderJob::resolve_film() {
    const size_t n = samples_.size();
    film_.rgb.assign(3 * n, 0.0f);
    film_.albedo.assign(3 * n, 0.0f);
    film_.normal.assign(3 * n, 0.0f);
    film_.emission.assign(3 * n, 0.0f);
    film_.variance.assign(3 * n, 0.0f);
    film_.depth.assign(n, 0.0f);
    film_.alpha.assign(n, 0.0f);
    for (size_t pix = 0; pix < n; ++pix) {
        int ns = samples_[pix];
        if (ns == 0) continue;
        double inv = 1.0 / ns;
        for (int c = 0; c < 3; ++c) {
            double mean = sum_L_[3 * pix + c] * inv;
            film_.rgb[3 * pix + c] = float(mean);
            // Unbiased sample variance, divided by the count: the variance of the pixel's estimate.
            double var = ns > 1 ? std::max(0.0, (sum_L2_[3 * pix + c] - mean * sum_L_[3 * pix + c]) / (ns - 1)) * inv
                                : 0.0;
            film_.variance[3 * pix + c] = float(var);
            film_.albedo[3 * pix + c] = float(sum_albedo_[3 * pix + c] * inv);
            film_.emission[3 * pix + c] = float(sum_emission_[3 * pix + c] * inv);
        }
        store_unit_normal(sum_normal_, pix, film_.normal);
        film_.depth[pix] = float(sum_depth_[pix] * inv);
        film_.alpha[pix] = float(sum_alpha_[pix] * inv);
    }
}

void RenderJob::join() {
    if (!joined_) {
        for (auto &t : threads_)
            if (t.joinable()) t.join();
        joined_ = true;
        double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time_).count();
        stats_.phase_seconds.emplace_back("render", seconds);
        for (const auto &c : thread_counters_) stats_.counters.add(c);
        stats_.samples = stats_.counters.camera_rays;
        stats_.passes = passes_done_.load();
        stats_.spp = samples_.empty() ? 0 : *std::min_element(samples_.begin(), samples_.end());
        stats_.cancelled = cancel_.load() && !error_ && stats_.passes < total_passes_ && !stop_after_pass_.load();
        resolve_film();
    }
    if (error_) std::rethrow_exception(error_);
}

}  // namespace lvox
