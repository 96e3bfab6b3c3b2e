#include "lvox/render.h"

#include <algorithm>
#include <stdexcept>

namespace lvox {

RenderJob::RenderJob(std::shared_ptr<const Scene> scene, std::shared_ptr<Integrator> integrator,
                     const RenderOptions &options)
    : scene_(std::move(scene)), integrator_(std::move(integrator)), options_(options) {
    if (!scene_ || !scene_->built()) throw std::invalid_argument("scene must be built before rendering");
    if (options_.width < 1 || options_.height < 1 || options_.width > 32768 || options_.height > 32768)
        throw std::invalid_argument("film width and height must be in [1, 32768]");
    if (options_.tile_size < 1) throw std::invalid_argument("tile_size must be >= 1");
    if (options_.threads <= 0) options_.threads = int(std::max(1u, std::thread::hardware_concurrency()));
    size_t n = size_t(options_.width) * options_.height;
    film_.width = options_.width;
    film_.height = options_.height;
    film_.rgb.assign(3 * n, 0.0f);
    film_.albedo.assign(3 * n, 0.0f);
    film_.normal.assign(3 * n, 0.0f);
    film_.depth.assign(n, 0.0f);
    film_.alpha.assign(n, 0.0f);
    tiles_x_ = (options_.width + options_.tile_size - 1) / options_.tile_size;
    tiles_y_ = (options_.height + options_.tile_size - 1) / options_.tile_size;
}

RenderJob::~RenderJob() {
    cancel();
    for (auto &t : threads_)
        if (t.joinable()) t.join();
}

void RenderJob::start() {
    if (started_) throw std::logic_error("render job already started");
    started_ = true;
    start_time_ = std::chrono::steady_clock::now();
    auto pre = integrator_->preprocess(*scene_);
    stats_.phase_seconds = pre;
    stats_.threads = options_.threads;
    start_time_ = std::chrono::steady_clock::now();
    thread_counters_.assign(options_.threads, RayCounters{});
    workers_running_ = options_.threads;
    for (int i = 0; i < options_.threads; ++i) threads_.emplace_back(&RenderJob::worker, this, i);
}

void RenderJob::worker(int thread_index) {
    try {
        const int tiles = tiles_x_ * tiles_y_;
        while (!cancel_.load(std::memory_order_relaxed)) {
            int tile = next_tile_.fetch_add(1);
            if (tile >= tiles) break;
            render_tile(tile, thread_counters_[thread_index]);
            tiles_done_.fetch_add(1);
        }
    } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
        cancel_.store(true);
    }
    workers_running_.fetch_sub(1);
}

void RenderJob::render_tile(int tile, RayCounters &counters) {
    const int ts = options_.tile_size;
    const int x0 = (tile % tiles_x_) * ts, y0 = (tile / tiles_x_) * ts;
    const int x1 = std::min(x0 + ts, options_.width), y1 = std::min(y0 + ts, options_.height);
    const int spp = integrator_->samples_per_pixel();
    const float inv_spp = 1.0f / float(spp);
    const Scene &scene = *scene_;
    for (int y = y0; y < y1; ++y) {
        if (cancel_.load(std::memory_order_relaxed)) return;
        for (int x = x0; x < x1; ++x) {
            size_t pix = size_t(y) * options_.width + x;
            PCG32 rng = pixel_rng(options_.seed, pix);
            PixelSample acc;
            for (int s = 0; s < spp; ++s) {
                Ray ray = scene.camera().generate_ray(float(x) + rng.next_float(), float(y) + rng.next_float(),
                                                      options_.width, options_.height);
                PixelSample ps = integrator_->sample(scene, ray, rng, counters);
                // A non-finite sample is a bug upstream; drop it rather than poison the pixel.
                if (!is_finite(ps.L)) ps.L = RGB(0.0f);
                acc.L += ps.L;
                acc.albedo += ps.albedo;
                acc.normal += ps.normal;
                acc.depth += ps.depth;
                acc.alpha += ps.alpha;
            }
            film_.rgb[3 * pix + 0] = acc.L.x * inv_spp;
            film_.rgb[3 * pix + 1] = acc.L.y * inv_spp;
            film_.rgb[3 * pix + 2] = acc.L.z * inv_spp;
            film_.albedo[3 * pix + 0] = acc.albedo.x * inv_spp;
            film_.albedo[3 * pix + 1] = acc.albedo.y * inv_spp;
            film_.albedo[3 * pix + 2] = acc.albedo.z * inv_spp;
            float nl = length(acc.normal);
            Vec3f n = nl > 0.0f ? acc.normal / nl : Vec3f(0.0f);
            film_.normal[3 * pix + 0] = n.x;
            film_.normal[3 * pix + 1] = n.y;
            film_.normal[3 * pix + 2] = n.z;
            film_.depth[pix] = acc.depth * inv_spp;
            film_.alpha[pix] = acc.alpha * inv_spp;
        }
    }
}

bool RenderJob::wait_for(std::chrono::milliseconds timeout) {
    auto deadline = std::chrono::steady_clock::now() + timeout;
    while (workers_running_.load() > 0) {
        if (std::chrono::steady_clock::now() >= deadline) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return true;
}

double RenderJob::progress() const {
    int tiles = tiles_x_ * tiles_y_;
    return tiles > 0 ? double(tiles_done_.load()) / double(tiles) : 1.0;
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
        stats_.cancelled = cancel_.load() && tiles_done_.load() < tiles_x_ * tiles_y_;
    }
    if (error_) std::rethrow_exception(error_);
}

}  // namespace lvox
