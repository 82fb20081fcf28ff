#pragma once
// Numbers into JSON output: a NaN or an infinity (a value that does not
// exist, such as an error from fewer than two samples) is written as null,
// which JSON has, rather than as a number it has not.
#include <cmath>
#include <nlohmann/json.hpp>
#include <vector>

namespace jamix::study {

inline nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

inline nlohmann::json numbers_or_null(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(number_or_null(x));
  return a;
}

}  // namespace jamix::study
