#pragma once
// A number for a JSON document: JSON has no NaN or infinity, so a value that is not finite is written as null
// (docs/formats.md, "summary.json"). One definition for every summary, study and report writer.
#include <cmath>

#include <nlohmann/json.hpp>

namespace phonenav {

inline nlohmann::json json_number(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

}  // namespace phonenav
