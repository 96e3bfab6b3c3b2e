// The settings registry: every integrator's table parses, coerces and refuses values by its specs.
#include <gtest/gtest.h>

#include <set>
#include <stdexcept>
#include <string>

#include "lvox/integrator_registry.h"
#include "lvox/integrators/pcb.h"

using namespace lvox;

namespace {
std::string error_of(const std::string &name, const SettingValues &values) {
    try {
        validate_integrator_settings(name, values);
    } catch (const std::invalid_argument &e) {
        return e.what();
    }
    return "";
}
}  // namespace

TEST(SettingsRegistry, EveryIntegratorHasADocAndEachSettingItsSpec) {
    std::set<std::string> names;
    for (const IntegratorInfo &info : integrator_registry()) {
        EXPECT_TRUE(names.insert(info.name).second) << info.name << " registered twice";
        EXPECT_FALSE(info.doc.empty()) << info.name;
        std::set<std::string> seen;
        for (const SettingSpec &spec : info.settings) {
            EXPECT_TRUE(seen.insert(spec.name).second) << info.name << "." << spec.name << " declared twice";
            EXPECT_FALSE(spec.doc.empty()) << info.name << "." << spec.name;
            // The default itself is allowed, and numbers have a range, words their choices.
            EXPECT_NO_THROW(coerce_setting(spec, spec.default_value)) << info.name << "." << spec.name;
            if (spec.type == SettingType::Int || spec.type == SettingType::Float) EXPECT_TRUE(spec.has_range) << spec.name;
            if (spec.type == SettingType::String) EXPECT_FALSE(spec.choices.empty()) << spec.name;
        }
        // A default-constructed integrator is valid.
        EXPECT_NO_THROW(make_integrator(info.name, {})) << info.name;
    }
    EXPECT_EQ(names, (std::set<std::string>{"direct", "mc", "pcb", "pcbex"}));
}

TEST(SettingsRegistry, ValuesAreCoercedToTheirTypes) {
    SettingValues out = validate_integrator_settings("pcbex", {{"spp", 4.0}, {"cluster_cut", int64_t(1)}});
    EXPECT_EQ(std::get<int64_t>(out.at("spp")), 4);
    EXPECT_DOUBLE_EQ(std::get<double>(out.at("cluster_cut")), 1.0);
    EXPECT_NE(error_of("pcbex", {{"spp", 4.5}}).find("spp must be an integer, got 4.5"), std::string::npos);
    EXPECT_NE(error_of("pcbex", {{"lvoxel_adaptive", int64_t(1)}}).find("must be true or false"), std::string::npos);
    EXPECT_NE(error_of("direct", {{"shadow_estimator", int64_t(1)}}).find("must be a string"), std::string::npos);
}

TEST(SettingsRegistry, RangesAndChoicesAreEnforcedWithTheirBounds) {
    EXPECT_EQ(error_of("direct", {{"spp", int64_t(0)}}), "integrator 'direct': spp must be in [1, 1048576], got 0");
    EXPECT_EQ(error_of("pcbex", {{"volume_light_threshold", 0.0}}),
              "integrator 'pcbex': volume_light_threshold must be in (0, 1], got 0");
    EXPECT_EQ(error_of("direct", {{"shadow_estimator", std::string("guess")}}),
              "integrator 'direct': shadow_estimator must be one of: march, ratio; got 'guess'");
    EXPECT_NE(error_of("mc", {{"max_depth", int64_t(0)}}).find("-1 (unlimited)"), std::string::npos);
    // In range as a double but infinite as the float the setting is stored in.
    EXPECT_NE(error_of("pcbex", {{"surfel_radius", 1e300}}).find("surfel_radius must be in [0, inf)"), std::string::npos);
    EXPECT_NE(error_of("pcbex", {{"lvoxel_min_size", 8.0}, {"lvoxel_size", 4.0}}).find("lvoxel_min_size"),
              std::string::npos);
}

TEST(SettingsRegistry, PcbHasNoLvoxelSettingsAndUnknownNamesListTheKnownOnes) {
    std::string e = error_of("pcb", {{"lvoxel_size", 2.0}});
    EXPECT_NE(e.find("integrator 'pcb': no setting 'lvoxel_size'; its settings are: spp, "), std::string::npos) << e;
    EXPECT_EQ(e.find("lvoxel_"), e.find("lvoxel_size"));  // listed nowhere but in the name asked for
    EXPECT_EQ(error_of("pcbex", {{"lvoxel_size", 2.0}}), "");
    EXPECT_THROW(integrator_info("nope"), std::invalid_argument);
}

TEST(SettingsRegistry, AStructFilledInCppIsCheckedByTheSameTable) {
    PcbSettings s;
    s.gather_samples = 0;
    EXPECT_THROW(s.validate(), std::invalid_argument);
    s.gather_samples = 64;
    EXPECT_NO_THROW(s.validate());
    s.view_fov = 179.0f;  // the open end of (1, 179)
    EXPECT_THROW(s.validate(), std::invalid_argument);
}
