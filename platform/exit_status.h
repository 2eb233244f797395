// How a child process ended, in words, for error messages.
//
// Contract: DescribeWaitStatus(status) takes a waitpid() status and returns
// "exited with code N" or "was killed by SIGNAME (what that usually means)"
// — e.g. SIGILL: "illegal instruction: a CPU feature the binary or
// OPENBLAS_CORETYPE needs is missing". DescribeExitCode(code) does the same
// for a shell-style code (128 + signal for a signal death, as `$?` and the
// CLI's child runner report it). Pure functions, thread-safe.
#pragma once

#include <string>

namespace e2eaff::platform {

std::string DescribeWaitStatus(int wait_status);
std::string DescribeExitCode(int code);

}  // namespace e2eaff::platform
