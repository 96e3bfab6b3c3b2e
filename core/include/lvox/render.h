// Renders a scene with an integrator on a pool of threads, tile by tile, with progress and cancel.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "lvox/integrator.h"

namespace lvox {

// The one set of render limits (the bindings show them to Python, whose checks use them).
constexpr int kMaxFilmSize = 16384;  // pixels per side
constexpr int kMaxThreads = 1024;

struct RenderOptions {
    int width = 320;
    int height = 240;
    uint64_t seed = 0;
    int threads = 0;      // 0: all hardware threads; at most kMaxThreads
    int tile_size = 16;
    bool keep_preview = false;  // after each pass but the last, keep the image so far for preview() (a copy a pass)
    size_t memory_budget = 0;   // bytes preprocessing (the point cloud) may allocate; 0: no limit
};

// Linear RGB and AOVs, row-major, top row first. `variance` is the per-channel variance of each
// pixel's mean (sample variance / samples), from the per-sample radiance.
struct Film {
    int width = 0, height = 0;
    std::vector<float> rgb, albedo, normal, emission, depth, alpha, variance;
};

struct RenderStats {
    std::vector<std::pair<std::string, double>> phase_seconds;
    std::vector<std::pair<std::string, double>> integrator;  // the integrator's own statistics
    RayCounters counters;
    uint64_t samples = 0;     // camera samples traced
    int passes = 0;           // progressive passes completed
    int spp = 0;              // samples per pixel in the result
    int threads = 0;
    bool cancelled = false;
};

// A render in progress. start() returns at once; the caller polls wait_for() and progress(), and may
// cancel() from any thread. Rendering never touches the caller's thread, so a binding can release
// the interpreter lock while it waits.
class RenderJob {
  public:
    RenderJob(std::shared_ptr<const Scene> scene, std::shared_ptr<Integrator> integrator, const RenderOptions &options);
    ~RenderJob();
    RenderJob(const RenderJob &) = delete;
    RenderJob &operator=(const RenderJob &) = delete;

    void start();
    // True once every worker has finished (done, cancelled, or failed).
    bool wait_for(std::chrono::milliseconds timeout);
    void cancel() { cancel_.store(true); }
    bool cancelled() const { return cancel_.load(); }
    // Fraction of tiles finished, in [0, 1].
    double progress() const;
    // Joins the workers; rethrows the first worker exception.
    void join();

    // The image after the last finished pass but the render's last (linear RGB, row-major), with the albedo and normal
    // guides and the directly seen emission a denoiser needs, and how many passes it holds; empty until one pass is done, and only
    // with RenderOptions::keep_preview.
    struct Preview {
        std::vector<float> rgb, albedo, normal, emission;
    };
    int preview_passes() const { return preview_passes_.load(); }
    Preview preview() const;

    Film &film() { return film_; }
    const RenderStats &stats() const { return stats_; }

  private:
    void worker(int thread_index);
    void render_tile(int tile, int pass, RayCounters &counters);
    // Waits for every worker to finish the pass; the last to arrive decides, for all of them,
    // whether another pass starts (so no worker can start a pass the others skip).
    bool end_of_pass();
    void resolve_film();

    std::shared_ptr<const Scene> scene_;
    std::shared_ptr<Integrator> integrator_;
    RenderOptions options_;
    Film film_;
    RenderStats stats_;
    int tiles_x_ = 0, tiles_y_ = 0;
    int total_passes_ = 1, pass_spp_ = 1, spp_ = 1;
    double time_budget_ = 0.0;
    // Accumulated sums per pixel over all passes.
    std::vector<double> sum_L_, sum_L2_;
    std::vector<float> sum_albedo_, sum_normal_, sum_emission_, sum_depth_, sum_alpha_;
    std::vector<int> samples_;
    // Pass barrier.
    std::mutex barrier_mutex_;
    std::condition_variable barrier_cv_;
    int barrier_waiting_ = 0;
    int barrier_size_ = 0;  // workers actually running (fewer if a thread failed to start)
    bool run_next_pass_ = true;
    uint64_t barrier_generation_ = 0;
    std::atomic<int> passes_done_{0};
    std::atomic<bool> stop_after_pass_{false};
    std::atomic<int> next_tile_{0};
    std::atomic<int> tiles_done_{0};
    std::atomic<int> workers_running_{0};
    std::atomic<bool> cancel_{false};
    std::vector<std::thread> threads_;
    std::vector<RayCounters> thread_counters_;
    std::mutex mutex_;
    std::mutex done_mutex_;
    std::condition_variable done_cv_;
    std::exception_ptr error_;
    // Preprocessing runs on worker 0 (with the whole pool of threads at its disposal) so that
    // start() returns at once and the caller can poll progress and cancel it like the pixels.
    mutable std::mutex preprocess_mutex_;
    std::condition_variable preprocess_cv_;
    bool preprocessed_ = false;
    std::chrono::steady_clock::time_point start_time_;
    bool joined_ = false;
    bool started_ = false;
    // The per-pass preview, written by the last worker of a pass while the others wait at the barrier.
    mutable std::mutex preview_mutex_;
    Preview preview_;
    std::atomic<int> preview_passes_{0};
    void keep_preview();
};

}  // namespace lvox
