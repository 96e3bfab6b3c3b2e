#include "lvox/integrator_registry.h"

#include <stdexcept>

#include "lvox/integrators/direct.h"
#include "lvox/integrators/path.h"
#include "lvox/integrators/pcb.h"

namespace lvox {

const std::vector<IntegratorInfo> &integrator_registry() {
    // The one list of integrator names: each entry is declared beside its settings struct.
    static const std::vector<IntegratorInfo> registry = {
        direct_integrator_info(),
        path_integrator_info(),
        pcb_integrator_info(false),
        pcb_integrator_info(true),
    };
    return registry;
}

namespace {
std::string available() {
    std::string out;
    for (const IntegratorInfo &info : integrator_registry()) out += (out.empty() ? "" : ", ") + info.name;
    return out;
}
}  // namespace

const IntegratorInfo &integrator_info(const std::string &name) {
    for (const IntegratorInfo &info : integrator_registry())
        if (info.name == name) return info;
    throw std::invalid_argument("unknown integrator '" + name + "'; available: " + available());
}

std::shared_ptr<Integrator> make_integrator(const std::string &name, const SettingValues &settings) {
    const IntegratorInfo &info = integrator_info(name);
    try {
        return info.make(settings);
    } catch (const std::invalid_argument &e) {
        throw std::invalid_argument("integrator '" + name + "': " + e.what());
    }
}

SettingValues validate_integrator_settings(const std::string &name, const SettingValues &settings) {
    const IntegratorInfo &info = integrator_info(name);
    try {
        return info.normalise(settings);
    } catch (const std::invalid_argument &e) {
        throw std::invalid_argument("integrator '" + name + "': " + e.what());
    }
}

}  // namespace lvox
