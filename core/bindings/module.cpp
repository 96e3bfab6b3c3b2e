// The private extension lvox._core: every pybind11 binding of the core is registered here.
#include "common.h"

namespace lvox::bindings {
void bind_geometry(py::module_ &m);
void bind_scene(py::module_ &m);
void bind_render(py::module_ &m);
void bind_pointcloud(py::module_ &m);
void bind_march(py::module_ &m);
}  // namespace lvox::bindings

PYBIND11_MODULE(_core, m) {
    m.doc() = "lvox C++ core (private): scenes, acceleration structures, media and integrators";
    m.attr("__version__") = "0.1.0";
    lvox::bindings::bind_geometry(m);
    lvox::bindings::bind_scene(m);
    lvox::bindings::bind_render(m);
    lvox::bindings::bind_pointcloud(m);
    lvox::bindings::bind_march(m);  // after bind_scene: it adds to Scene
}
