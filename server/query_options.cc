#include "server/query_options.h"

#include <limits>
#include <set>
#include <string>
#include <type_traits>

#include "absl/strings/str_cat.h"
#include "server/json_integer.h"

namespace e2eaff::server {

absl::StatusOr<QueryBatchOptions> QueryBatchOptions::FromJson(const nlohmann::json& j) {
  QueryBatchOptions o;
  if (!j.is_object()) return absl::InvalidArgumentError("server.query must be an object");
  static const std::set<std::string> kKeys = {"batching",  "max_batch_requests", "max_batch_points",
                                              "max_delay_ms", "max_queue",       "default_deadline_ms"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (kKeys.count(it.key()) == 0) {
      return absl::InvalidArgumentError(absl::StrCat("unknown config key 'server.query.", it.key(), "'"));
    }
  }
  auto get = [&](const char* key, auto* out) -> absl::Status {
    auto it = j.find(key);
    if (it == j.end()) return absl::OkStatus();
    using T = std::decay_t<decltype(*out)>;
    const bool type_ok = std::is_same_v<T, bool> ? it->is_boolean()
                         : std::is_integral_v<T> ? it->is_number_integer()
                                                 : it->is_number();
    if (!type_ok) {
      return absl::InvalidArgumentError(
          absl::StrCat("server.query.", key, " has the wrong type (", it->type_name(), ")"));
    }
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      // get<int>() of 4294967297 would silently give 1.
      if (!JsonIntegerFits<T>(*it)) {
        return absl::InvalidArgumentError(absl::StrCat("server.query.", key, " = ", it->dump(), " is outside [",
                                                       std::numeric_limits<T>::min(), ", ",
                                                       std::numeric_limits<T>::max(), "]"));
      }
    }
    *out = it->get<T>();
    return absl::OkStatus();
  };
  for (absl::Status st : {get("batching", &o.batching), get("max_batch_requests", &o.max_batch_requests),
                          get("max_batch_points", &o.max_batch_points), get("max_delay_ms", &o.max_delay_ms),
                          get("max_queue", &o.max_queue), get("default_deadline_ms", &o.default_deadline_ms)}) {
    if (!st.ok()) return st;
  }
  if (o.max_batch_requests < 1 || o.max_batch_requests > 4096)
    return absl::InvalidArgumentError("server.query.max_batch_requests must be in [1, 4096]");
  if (o.max_batch_points < 16) return absl::InvalidArgumentError("server.query.max_batch_points must be >= 16");
  if (!(o.max_delay_ms >= 0 && o.max_delay_ms <= 10000))
    return absl::InvalidArgumentError("server.query.max_delay_ms must be in [0, 10000]");
  if (o.max_queue < 1 || o.max_queue > 1000000)
    return absl::InvalidArgumentError("server.query.max_queue must be in [1, 1000000]");
  if (!(o.default_deadline_ms > 0 && o.default_deadline_ms <= 3.6e6))
    return absl::InvalidArgumentError("server.query.default_deadline_ms must be in (0, 3600000]");
  return o;
}

}  // namespace e2eaff::server
