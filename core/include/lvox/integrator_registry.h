// The integrators this build provides, by name: each with its doc, its settings' specs, and a factory
// that parses and validates a settings map before building one. The only list of integrator names
// is in integrator_registry.cpp; everything else (bindings, CLI, app, bench) walks this registry.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "lvox/integrator.h"
#include "lvox/settings.h"

namespace lvox {

struct IntegratorInfo {
    std::string name;
    std::string doc;  // one line: what it computes
    bool point_cloud = false;  // its preprocessing builds a point cloud (surfels, lvoxels, octree)
    std::vector<SettingSpec> settings;
    // Both throw std::invalid_argument naming the setting; `make` builds the integrator once.
    std::function<SettingValues(const SettingValues &)> normalise;  // the values coerced to their types
    std::function<std::shared_ptr<Integrator>(const SettingValues &)> make;
};

const std::vector<IntegratorInfo> &integrator_registry();

// std::invalid_argument "unknown integrator 'x'; available: ..." for a name not registered.
const IntegratorInfo &integrator_info(const std::string &name);

// Parses, validates and builds; errors are prefixed "integrator 'name': ".
std::shared_ptr<Integrator> make_integrator(const std::string &name, const SettingValues &settings);

// Parses and validates without building; returns the values coerced to their settings' types.
SettingValues validate_integrator_settings(const std::string &name, const SettingValues &settings);

// Makes an IntegratorInfo from a settings table (whose struct's validate() adds the cross-field checks)
// and a constructor.
template <typename S>
IntegratorInfo make_integrator_info(std::string name, std::string doc, const SettingTable<S> &table,
                                    std::function<std::shared_ptr<Integrator>(const S &)> build) {
    IntegratorInfo info;
    info.name = std::move(name);
    info.doc = std::move(doc);
    info.settings = table.specs();
    info.normalise = [&table](const SettingValues &values) {
        SettingValues coerced;
        table.parse(values, &coerced).validate();
        return coerced;
    };
    info.make = [&table, build](const SettingValues &values) { return build(table.parse(values)); };
    return info;
}

}  // namespace lvox
