// Deterministic parallel loops. Work is cut into fixed chunks and every result is written by index,
// so what a loop produces never depends on the thread count or on which thread ran which chunk.
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace lvox {

// Calls body(begin, end) over [0, n) in chunks of `chunk` on `threads` threads (the caller's
// thread is one of them). The first exception thrown by a body is rethrown after all have stopped.
template <typename F>
void parallel_for(size_t n, int threads, size_t chunk, F &&body) {
    chunk = std::max<size_t>(1, chunk);
    if (n == 0) return;
    size_t chunks = (n + chunk - 1) / chunk;
    int workers = int(std::min<size_t>(std::max(1, threads), chunks));
    if (workers <= 1) {
        body(size_t(0), n);
        return;
    }
    std::atomic<size_t> next{0};
    std::exception_ptr error;
    std::mutex error_mutex;
    auto work = [&]() {
        try {
            while (true) {
                size_t begin = next.fetch_add(chunk);
                if (begin >= n) break;
                body(begin, std::min(n, begin + chunk));
            }
        } catch (...) {
            std::lock_guard<std::mutex> lock(error_mutex);
            if (!error) error = std::current_exception();
            next.store(n);
        }
    };
    std::vector<std::thread> pool;
    pool.reserve(workers - 1);
    try {
        for (int i = 1; i < workers; ++i) pool.emplace_back(work);
    } catch (...) {
        // Fewer threads than asked for: the ones that exist (and this one) finish the loop.
    }
    work();
    for (auto &t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

}  // namespace lvox
