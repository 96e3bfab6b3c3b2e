// Helpers shared by the binding files: numpy <-> core conversions.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include "lvox/vecmath.h"

namespace py = pybind11;

namespace lvox::bindings {

inline Vec3f to_vec3(const std::vector<float> &v, const char *what) {
    if (v.size() != 3) throw py::value_error(std::string(what) + " must have 3 components, got " + std::to_string(v.size()));
    return {v[0], v[1], v[2]};
}

inline Transform to_transform(const py::array_t<double, py::array::c_style | py::array::forcecast> &a,
                              const char *what) {
    if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
        throw py::value_error(std::string(what) + " must be a 4x4 matrix");
    Transform t;
    auto r = a.unchecked<2>();
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) t.m[i * 4 + j] = r(i, j);
    return t;
}

// Hands a std::vector to numpy without copying: the array owns the vector through a capsule.
template <typename T>
py::array_t<T> vector_to_array(std::vector<T> &&values, std::vector<py::ssize_t> shape) {
    auto *heap = new std::vector<T>(std::move(values));
    py::capsule owner(heap, [](void *p) { delete static_cast<std::vector<T> *>(p); });
    std::vector<py::ssize_t> strides(shape.size());
    py::ssize_t stride = sizeof(T);
    for (size_t i = shape.size(); i-- > 0;) {
        strides[i] = stride;
        stride *= shape[i];
    }
    return py::array_t<T>(shape, strides, heap->data(), owner);
}

// Points as an (N, 3) float32 array (a copy only when the input is not already one).
using Points = py::array_t<float, py::array::c_style | py::array::forcecast>;

inline void check_points(const Points &a, const char *what) {
    if (a.ndim() != 2 || a.shape(1) != 3)
        throw py::value_error(std::string(what) + " must be an (N, 3) array");
}

}  // namespace lvox::bindings
