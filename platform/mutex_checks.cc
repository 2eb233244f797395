#include "platform/mutex_checks.h"

#include <cstdio>
#include <cstdlib>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"

namespace e2eaff::platform {

DeadlockDetectionDecision ParseDeadlockDetection(const char* value) {
  DeadlockDetectionDecision d;
  const std::string v = absl::AsciiStrToLower(value == nullptr ? "" : value);
  if (v.empty() || v == "off" || v == "ignore") return d;
  if (v == "report") {
    d.mode = absl::OnDeadlockCycle::kReport;
  } else if (v == "abort") {
    d.mode = absl::OnDeadlockCycle::kAbort;
  } else {
    d.note = absl::StrCat("E2EAFF_ABSL_DEADLOCK_DETECTION='", value,
                          "' is not one of off, report, abort: the deadlock detector stays off");
  }
  return d;
}

void ConfigureAbslDeadlockDetection() {
  const DeadlockDetectionDecision d = ParseDeadlockDetection(std::getenv("E2EAFF_ABSL_DEADLOCK_DETECTION"));
  if (!d.note.empty()) std::fprintf(stderr, "%s\n", d.note.c_str());
  absl::SetMutexDeadlockDetectionMode(d.mode);
}

}  // namespace e2eaff::platform
