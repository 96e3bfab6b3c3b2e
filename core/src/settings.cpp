#include "lvox/settings.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace lvox {

const char *setting_type_name(SettingType type) {
    switch (type) {
        case SettingType::Bool: return "bool";
        case SettingType::Int: return "int";
        case SettingType::Float: return "float";
        case SettingType::String: return "str";
    }
    return "?";
}

namespace {

std::string number_str(double v) {
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

const char *type_words(SettingType type) {
    switch (type) {
        case SettingType::Bool: return "true or false";
        case SettingType::Int: return "an integer";
        case SettingType::Float: return "a number";
        case SettingType::String: return "a string";
    }
    return "?";
}

[[noreturn]] void wrong_type(const SettingSpec &spec, const SettingValue &v) {
    throw std::invalid_argument(spec.name + " must be " + type_words(spec.type) + ", got " + setting_value_str(v));
}

}  // namespace

bool SettingRange::contains(double v) const {
    if (!std::isfinite(v)) return false;
    if (min_open ? !(v > min) : !(v >= min)) return false;
    if (max_open ? !(v < max) : !(v <= max)) return false;
    return true;
}

std::string SettingRange::str() const {
    return std::string(min_open ? "(" : "[") + number_str(min) + ", " + number_str(max) + (max_open ? ")" : "]");
}

std::string setting_value_str(const SettingValue &v) {
    if (const bool *b = std::get_if<bool>(&v)) return *b ? "true" : "false";
    if (const int64_t *i = std::get_if<int64_t>(&v)) return std::to_string(*i);
    if (const double *d = std::get_if<double>(&v)) return number_str(*d);
    return "'" + std::get<std::string>(v) + "'";
}

double float_setting_as_decimal(float v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.7g", double(v));
    return std::strtod(buf, nullptr);
}

SettingValue coerce_setting(const SettingSpec &spec, const SettingValue &v) {
    SettingValue out = v;
    switch (spec.type) {
        case SettingType::Bool:
            if (!std::holds_alternative<bool>(v)) wrong_type(spec, v);
            return out;
        case SettingType::String: {
            const std::string *s = std::get_if<std::string>(&v);
            if (!s) wrong_type(spec, v);
            if (!spec.choices.empty()) {
                bool allowed = false;
                std::string list;
                for (const std::string &c : spec.choices) {
                    allowed = allowed || c == *s;
                    list += (list.empty() ? "" : ", ") + c;
                }
                if (!allowed) throw std::invalid_argument(spec.name + " must be one of: " + list + "; got '" + *s + "'");
            }
            return out;
        }
        case SettingType::Int: {
            if (const double *d = std::get_if<double>(&v)) {
                // Whole floats within int64 are ints; the range below bounds them further.
                if (!(std::isfinite(*d) && *d == std::floor(*d) && std::fabs(*d) < 9.0e18)) wrong_type(spec, v);
                out = int64_t(*d);
            } else if (!std::holds_alternative<int64_t>(v)) {
                wrong_type(spec, v);
            }
            double x = double(std::get<int64_t>(out));
            if (spec.has_range && !spec.range.contains(x))
                throw std::invalid_argument(spec.name + " must be in " + spec.range.str() + ", got " + setting_value_str(out));
            return out;
        }
        case SettingType::Float: {
            if (const int64_t *i = std::get_if<int64_t>(&v)) {
                out = double(*i);
            } else if (!std::holds_alternative<double>(v)) {
                wrong_type(spec, v);
            }
            double x = std::get<double>(out);
            if (spec.has_range && !spec.range.contains(x))
                throw std::invalid_argument(spec.name + " must be in " + spec.range.str() + ", got " + setting_value_str(out));
            return out;
        }
    }
    return out;
}

}  // namespace lvox
