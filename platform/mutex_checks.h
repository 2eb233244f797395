// Abseil's mutex deadlock detector, off in e2eaff-server, sim_worker and
// e2eaffctl unless asked for.
//
// Why: Debian builds Abseil without NDEBUG, so absl::Mutex (which gRPC's locks
// wrap) runs its debug-only deadlock detector by default: every Lock records
// the held-lock graph in a process-wide GraphCycles under one global lock,
// and a cycle aborts the process. Measured on this machine it makes an
// uncontended Lock/Unlock 3.3x dearer (docs/PERFORMANCE_server.md "Abseil's
// deadlock detector"). Its graph lives in memory Abseil maps by raw syscalls,
// so under ThreadSanitizer its accesses also surface as reports with frames
// of whatever code last ran on that thread.
//
// Contract:
//  - ParseDeadlockDetection is the pure decision on the value of
//    E2EAFF_ABSL_DEADLOCK_DETECTION: unset, "", "off" or "ignore" -> kIgnore;
//    "report" -> kReport (log each cycle); "abort" -> kAbort (Abseil's
//    debug default); anything else -> kIgnore with a note naming the value.
//    Case-insensitive.
//  - ConfigureAbslDeadlockDetection() at the top of main(), before any thread
//    starts: applies the decision; prints the note (one line on stderr) only
//    for an unknown value.
#pragma once

#include <string>

#include "absl/synchronization/mutex.h"

namespace e2eaff::platform {

struct DeadlockDetectionDecision {
  absl::OnDeadlockCycle mode = absl::OnDeadlockCycle::kIgnore;
  std::string note;  // non-empty only for a value this list does not know
};

DeadlockDetectionDecision ParseDeadlockDetection(const char* value);

void ConfigureAbslDeadlockDetection();

}  // namespace e2eaff::platform
