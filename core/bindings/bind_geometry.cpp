// Bindings for the geometry internals that tests check directly: the BVH against brute force.
#include "common.h"
#include "released_gil.h"
#include "lvox/bvh.h"

namespace lvox::bindings {

namespace {

// A BVH over a standalone triangle mesh, for tests and scripts.
struct TriangleBVH {
    TriangleSoup soup;
    BVH bvh;
    std::vector<uint32_t> original_index;  // soup triangle -> input triangle
};

py::tuple intersect_many(const TriangleBVH &self, const Points &origins, const Points &directions, float tmin,
                         float tmax, bool brute_force) {
    check_points(origins, "origins");
    check_points(directions, "directions");
    if (origins.shape(0) != directions.shape(0)) throw py::value_error("origins and directions differ in length");
    size_t n = size_t(origins.shape(0));
    std::vector<float> t(n);
    std::vector<int64_t> prim(n);
    auto o = origins.unchecked<2>();
    auto d = directions.unchecked<2>();
    {
        ReleasedGil release;
        for (size_t i = 0; i < n; ++i) {
            Ray r{{o(i, 0), o(i, 1), o(i, 2)}, {d(i, 0), d(i, 1), d(i, 2)}};
            TriangleHit h = brute_force ? BVH::intersect_brute_force(self.soup, r, tmin, tmax)
                                        : self.bvh.intersect(self.soup, r, tmin, tmax);
            t[i] = h.valid() ? h.t : kInfinity;
            prim[i] = h.valid() ? int64_t(self.original_index[h.prim]) : -1;
        }
    }
    return py::make_tuple(vector_to_array(std::move(t), {py::ssize_t(n)}),
                          vector_to_array(std::move(prim), {py::ssize_t(n)}));
}

}  // namespace

void bind_geometry(py::module_ &m) {
    py::class_<TriangleBVH>(m, "TriangleBVH", "A SAH BVH over one triangle mesh (for tests and scripts).")
        .def(py::init([](const Points &vertices, py::array_t<int32_t, py::array::c_style | py::array::forcecast> faces,
                         int max_leaf_size) {
                 check_points(vertices, "vertices");
                 if (faces.ndim() != 2 || faces.shape(1) != 3) throw py::value_error("faces must be an (M, 3) array");
                 auto v = vertices.unchecked<2>();
                 auto f = faces.unchecked<2>();
                 auto self = std::make_unique<TriangleBVH>();
                 // Tag each triangle through its material slot so hits map back to input order.
                 for (py::ssize_t i = 0; i < f.shape(0); ++i) {
                     Vec3f p[3];
                     for (int c = 0; c < 3; ++c) {
                         int32_t idx = f(i, c);
                         if (idx < 0 || idx >= v.shape(0)) throw py::value_error("face index out of range");
                         p[c] = {v(idx, 0), v(idx, 1), v(idx, 2)};
                     }
                     self->soup.add(p[0], p[1], p[2], uint32_t(i));
                 }
                 BVHBuildSettings settings;
                 settings.max_leaf_size = max_leaf_size;
                 try {
                     ReleasedGil release;
                     self->bvh.build(self->soup, settings);
                 } catch (const std::invalid_argument &e) {
                     throw py::value_error(e.what());
                 }
                 self->original_index = self->soup.material;
                 return self;
             }),
             py::arg("vertices"), py::arg("faces"), py::arg("max_leaf_size") = 4)
        .def(
            "intersect",
            [](const TriangleBVH &self, const Points &o, const Points &d, float tmin, float tmax) {
                return intersect_many(self, o, d, tmin, tmax, false);
            },
            py::arg("origins"), py::arg("directions"), py::arg("tmin") = 0.0f, py::arg("tmax") = kInfinity,
            "Closest hits: (t, triangle index) per ray; t = inf and index -1 on a miss.")
        .def(
            "intersect_brute_force",
            [](const TriangleBVH &self, const Points &o, const Points &d, float tmin, float tmax) {
                return intersect_many(self, o, d, tmin, tmax, true);
            },
            py::arg("origins"), py::arg("directions"), py::arg("tmin") = 0.0f, py::arg("tmax") = kInfinity,
            "The same query answered by testing every triangle (the reference).")
        .def_property_readonly("node_count", [](const TriangleBVH &s) { return s.bvh.node_count(); })
        .def_property_readonly("depth", [](const TriangleBVH &s) { return s.bvh.depth(); })
        .def_property_readonly("bytes", [](const TriangleBVH &s) { return s.bvh.bytes() + s.soup.bytes(); });
}

}  // namespace lvox::bindings
