// SIGTERM / SIGINT as an event a thread can wait for.
//
// Contract: InstallStopSignalHandlers() (call early in main) installs
// handlers for SIGTERM and SIGINT that only write the signal number to a
// pipe (async-signal-safe), so whichever thread the kernel picks — including
// threads that libraries such as OpenBLAS start before main() — the process
// is not killed by the default action. WaitForStopSignal() blocks until a
// signal arrives (returns its number) or WakeStopSignalWaiter() is called
// (returns 0). Process-wide; thread-safe.
#pragma once

namespace e2eaff::rpc {

void InstallStopSignalHandlers();
int WaitForStopSignal();
void WakeStopSignalWaiter();

}  // namespace e2eaff::rpc
