// An integrator's settings, each declared once: name, type, default, a one-line doc (with the reason
// for the default where one was measured) and the range or the allowed values. A SettingTable over a
// settings struct is what parses a name -> value map into that struct, what checks a struct filled in
// C++, and what the registry (integrator_registry.h) shows to the bindings, the CLI, the app and docs.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace lvox {

using SettingValue = std::variant<bool, int64_t, double, std::string>;
using SettingValues = std::map<std::string, SettingValue>;

enum class SettingType { Bool, Int, Float, String };

// "bool", "int", "float" or "str" (the Python names, which is how the specs are shown).
const char *setting_type_name(SettingType type);

// The interval a numeric setting must lie in; an open end excludes its bound. Values must be finite.
struct SettingRange {
    double min = -std::numeric_limits<double>::infinity();
    double max = std::numeric_limits<double>::infinity();
    bool min_open = false, max_open = false;

    static SettingRange closed(double lo, double hi) { return {lo, hi, false, false}; }
    static SettingRange at_least(double lo) { return {lo, std::numeric_limits<double>::infinity(), false, true}; }
    static SettingRange above(double lo) { return {lo, std::numeric_limits<double>::infinity(), true, true}; }
    static SettingRange above_to(double lo, double hi) { return {lo, hi, true, false}; }  // (lo, hi]
    static SettingRange open(double lo, double hi) { return {lo, hi, true, true}; }
    static SettingRange from_below(double lo, double hi) { return {lo, hi, false, true}; }  // [lo, hi)

    bool contains(double v) const;
    std::string str() const;  // "[1, 1048576]", "(0, 1]", "[0, inf)"
};

struct SettingSpec {
    std::string name;
    SettingType type = SettingType::Float;
    SettingValue default_value;
    std::string doc;
    bool has_range = false;
    SettingRange range;
    std::vector<std::string> choices;  // String settings: the allowed values
};

// How a value is written in a message: 4, 0.5, true, 'march'.
std::string setting_value_str(const SettingValue &v);

// The value converted to a setting's type: an integral float is an int (JSON writes 4.0 as readily as
// 4), an int is a float; anything else of the wrong type throws std::invalid_argument, as does a value
// outside the range or the choices. The message names the setting (not the integrator).
SettingValue coerce_setting(const SettingSpec &spec, const SettingValue &v);

// A float default as the decimal it was written as (0.2f shows as 0.2, not 0.200000003).
double float_setting_as_decimal(float v);

template <typename S>
class SettingTable {
  public:
    SettingTable &add(const char *name, int S::*member, const char *doc, SettingRange range) {
        return push(name, SettingType::Int, doc, &range, {},
                    [member](S &s, const SettingValue &v) { s.*member = int(std::get<int64_t>(v)); },
                    [member](const S &s) { return SettingValue(int64_t(s.*member)); });
    }
    SettingTable &add(const char *name, float S::*member, const char *doc, SettingRange range) {
        return push(name, SettingType::Float, doc, &range, {},
                    [member, name, range](S &s, const SettingValue &v) {
                        s.*member = float(std::get<double>(v));
                        if (!std::isfinite(s.*member))  // in range as a double, but not as a float
                            throw std::invalid_argument(std::string(name) + " must be in " + range.str() +
                                                        ", got " + setting_value_str(v));
                    },
                    [member](const S &s) { return SettingValue(float_setting_as_decimal(s.*member)); });
    }
    SettingTable &add(const char *name, double S::*member, const char *doc, SettingRange range) {
        return push(name, SettingType::Float, doc, &range, {},
                    [member](S &s, const SettingValue &v) { s.*member = std::get<double>(v); },
                    [member](const S &s) { return SettingValue(s.*member); });
    }
    SettingTable &add(const char *name, bool S::*member, const char *doc) {
        return push(name, SettingType::Bool, doc, nullptr, {},
                    [member](S &s, const SettingValue &v) { s.*member = std::get<bool>(v); },
                    [member](const S &s) { return SettingValue(s.*member); });
    }
    SettingTable &add(const char *name, std::string S::*member, const char *doc, std::vector<std::string> choices) {
        return push(name, SettingType::String, doc, nullptr,
                    std::move(choices), [member](S &s, const SettingValue &v) { s.*member = std::get<std::string>(v); },
                    [member](const S &s) { return SettingValue(s.*member); });
    }

    // The specs, defaults taken from a default-constructed S.
    std::vector<SettingSpec> specs() const {
        std::vector<SettingSpec> out;
        for (const Field &f : fields_) out.push_back(f.spec);
        return out;
    }
    // The same table less the settings `drop` names (pcb: pcbex's table without the lvoxels').
    SettingTable without(const std::function<bool(const std::string &)> &drop) const {
        SettingTable t;
        for (const Field &f : fields_)
            if (!drop(f.spec.name)) t.fields_.push_back(f);
        return t;
    }
    // A default S with `values` stored in it; throws std::invalid_argument for an unknown name (listing
    // the known ones), a wrong type, or a value out of its range or choices. `coerced`, when given,
    // receives the values as converted to their settings' types.
    S parse(const SettingValues &values, SettingValues *coerced = nullptr) const {
        S s;
        for (const auto &kv : values) {
            const Field *f = find(kv.first);
            if (!f) throw std::invalid_argument("no setting '" + kv.first + "'; its settings are: " + joined_names());
            SettingValue v = coerce_setting(f->spec, kv.second);
            f->set(s, v);
            if (coerced) (*coerced)[kv.first] = std::move(v);
        }
        return s;
    }
    // Checks every field of a struct filled in C++ against its spec.
    void check(const S &s) const {
        for (const Field &f : fields_) coerce_setting(f.spec, f.get(s));
    }
    std::string joined_names() const {
        std::string out;
        for (const Field &f : fields_) out += (out.empty() ? "" : ", ") + f.spec.name;
        return out;
    }

  private:
    struct Field {
        SettingSpec spec;
        std::function<void(S &, const SettingValue &)> set;
        std::function<SettingValue(const S &)> get;
    };
    std::vector<Field> fields_;

    const Field *find(const std::string &name) const {
        for (const Field &f : fields_)
            if (f.spec.name == name) return &f;
        return nullptr;
    }
    SettingTable &push(const char *name, SettingType type, const char *doc, const SettingRange *range,
                       std::vector<std::string> choices, std::function<void(S &, const SettingValue &)> set,
                       std::function<SettingValue(const S &)> get) {
        Field f;
        f.spec.name = name;
        f.spec.type = type;
        f.spec.doc = doc;
        if (range) {
            f.spec.has_range = true;
            f.spec.range = *range;
        }
        f.spec.choices = std::move(choices);
        f.spec.default_value = get(S{});
        f.set = std::move(set);
        f.get = std::move(get);
        fields_.push_back(std::move(f));
        return *this;
    }
};

}  // namespace lvox
