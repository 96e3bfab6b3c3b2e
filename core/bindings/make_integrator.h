// An integrator made by name from a Python dict of settings (defined in bind_render.cpp; the names
// and settings come from the core registry, lvox/integrator_registry.h).
#pragma once

#include <memory>
#include <string>

#include "common.h"
#include "lvox/integrator.h"

namespace lvox::bindings {

// Raises ValueError for an unknown integrator or a bad setting (named in the message).
std::shared_ptr<Integrator> make_integrator(const std::string &name, const py::dict &settings);

}  // namespace lvox::bindings
