// The one way the bindings release the interpreter lock. Python ends a daemon thread that asks for the
// lock back once interpreter exit has begun (pthread_exit), and unwinding out of pybind11's release
// guard then calls std::terminate: a render or scene build left running in a daemon thread aborted the
// process at exit. So every release is counted, the exit hook (bind_render.cpp) waits until none is
// open, and after it nothing releases the lock any more (the work runs holding it; renders are cancelled).
#pragma once

#include <atomic>

#include <pybind11/pybind11.h>

namespace lvox::bindings {

inline std::atomic<int> g_open_releases{0};
inline std::atomic<bool> g_exiting{false};

class ReleasedGil {
  public:
    ReleasedGil() = default;
    ReleasedGil(const ReleasedGil &) = delete;
    ReleasedGil &operator=(const ReleasedGil &) = delete;

  private:
    // Counted while the lock is still held (so the exit hook, holding it, sees every open release);
    // uncounted once it is held again (members are destroyed in reverse order).
    struct Count {
        bool counted;
        Count() : counted(!g_exiting.load()) {
            if (counted) g_open_releases.fetch_add(1);
        }
        ~Count() {
            if (counted) g_open_releases.fetch_sub(1);
        }
    } count_;
    struct Release {
        PyThreadState *state = nullptr;
        explicit Release(bool release) {
            if (release) state = PyEval_SaveThread();
        }
        ~Release() {
            if (state) PyEval_RestoreThread(state);
        }
    } release_{count_.counted};
};

}  // namespace lvox::bindings
