// Whether a JSON integer fits a C++ integer type: nlohmann's get<T>()
// narrows silently (4294967297 as int gives 1), so config readers check
// first. Header-only; used by the run-configuration and query-option readers.
#pragma once

#include <cstdint>
#include <limits>
#include <type_traits>

#include <nlohmann/json.hpp>

namespace e2eaff::server {

// `v` must be a JSON integer (is_number_integer()).
template <typename T>
bool JsonIntegerFits(const nlohmann::json& v) {
  if (v.is_number_unsigned()) return v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max());
  const int64_t x = v.get<int64_t>();
  if (x < 0) return std::is_signed_v<T> && x >= static_cast<int64_t>(std::numeric_limits<T>::min());
  return static_cast<uint64_t>(x) <= static_cast<uint64_t>(std::numeric_limits<T>::max());
}

}  // namespace e2eaff::server
