// The OpenBLAS kernel choice (platform/openblas_core.h): the pure decision
// from CPU flags, and the three real programs started with OPENBLAS_CORETYPE
// unset / bad, which must report (--version) the family they chose after
// re-executing themselves. Child-exit descriptions
// (platform/exit_status.h) on real child processes killed by signals. The
// heap sample (platform/heap_usage.h) following a real allocation. Abseil's
// deadlock detector (platform/mutex_checks.h): the decision, and a real
// lock-order inversion that aborts under Abseil's default and passes once off.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "platform/exit_status.h"
#include "platform/heap_usage.h"
#include "platform/mutex_checks.h"
#include "platform/openblas_core.h"

namespace e2eaff::platform {
namespace {

CpuFlags Flags(bool avx512f, bool avx2, bool avx) {
  CpuFlags f;
  f.avx512f = avx512f;
  f.avx2 = avx2;
  f.avx = avx;
  return f;
}

TEST(OpenblasCore, UnsetIsChosenFromTheFlags) {
  CoreDecision d = ChooseOpenblasCore(nullptr, Flags(true, true, true));
  EXPECT_TRUE(d.changed);
  EXPECT_EQ(d.value.value_or(""), "SkylakeX");
  EXPECT_TRUE(d.note.empty()) << "choosing for an unset variable prints nothing";
  d = ChooseOpenblasCore("", Flags(false, true, true));
  EXPECT_TRUE(d.changed);
  EXPECT_EQ(d.value.value_or(""), "Haswell");
  // No AVX2: left to OpenBLAS's own detection, nothing to re-execute for.
  d = ChooseOpenblasCore(nullptr, Flags(false, false, true));
  EXPECT_FALSE(d.changed);
  EXPECT_FALSE(d.value.has_value());
}

TEST(OpenblasCore, AFamilyTheCpuCannotRunIsReplaced) {
  // The reported crash: SkylakeX on an AVX2-only CPU.
  CoreDecision d = ChooseOpenblasCore("SkylakeX", Flags(false, true, true));
  EXPECT_TRUE(d.changed);
  EXPECT_EQ(d.value.value_or(""), "Haswell");
  EXPECT_NE(d.note.find("OPENBLAS_CORETYPE=SkylakeX"), std::string::npos) << d.note;
  EXPECT_NE(d.note.find("AVX-512"), std::string::npos) << d.note;
  EXPECT_NE(d.note.find("SIGILL"), std::string::npos) << d.note;
  EXPECT_NE(d.note.find("Haswell"), std::string::npos) << d.note;
  // Case-insensitive, as OpenBLAS compares.
  d = ChooseOpenblasCore("skylakex", Flags(false, true, true));
  EXPECT_EQ(d.value.value_or(""), "Haswell");
  d = ChooseOpenblasCore("HASWELL", Flags(false, false, true));
  EXPECT_TRUE(d.changed);
  EXPECT_FALSE(d.value.has_value()) << "no family fits: unset, OpenBLAS detects";
  EXPECT_NE(d.note.find("AVX2"), std::string::npos) << d.note;
  EXPECT_NE(d.note.find("own CPU detection"), std::string::npos) << d.note;
  d = ChooseOpenblasCore("Sandybridge", Flags(false, false, false));
  EXPECT_TRUE(d.changed);
  EXPECT_NE(d.note.find("AVX,"), std::string::npos) << d.note;
  d = ChooseOpenblasCore("Zen", Flags(true, false, true));  // odd flags: avx512f without avx2
  EXPECT_EQ(d.value.value_or(""), "SkylakeX");
}

TEST(OpenblasCore, AFamilyTheCpuRunsOrAnUnknownNameIsKept) {
  for (const char* v : {"SkylakeX", "Haswell", "Zen", "Sandybridge", "Prescott", "Nehalem", "NoSuchCore"}) {
    CoreDecision d = ChooseOpenblasCore(v, Flags(true, true, true));
    EXPECT_FALSE(d.changed) << v;
    EXPECT_EQ(d.value.value_or(""), v);
    EXPECT_TRUE(d.note.empty()) << v;
  }
  EXPECT_FALSE(ChooseOpenblasCore("Prescott", Flags(false, false, false)).changed);
}

struct ProgramRun {
  int status = -1;
  std::string out;
};

// Runs `env -u OPENBLAS_CORETYPE ... BINARY --version` through the shell.
ProgramRun Version(const std::string& binary, const std::string& env) {
  const char* dir = std::getenv("E2EAFF_BINARY_DIR");
  const std::string cmd = "env -u OPENBLAS_CORETYPE -u E2EAFF_OPENBLAS_REEXEC -u E2EAFF_CPU_FLAGS_OVERRIDE " + env +
                          " " + (dir ? dir : ".") + "/" + binary + " --version 2>&1";
  ProgramRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  r.status = pclose(p);
  return r;
}

const char* kPrograms[] = {"server/e2eaff-server", "sim_worker/sim_worker", "cli/e2eaffctl"};

TEST(OpenblasCoreProcess, ProgramsStartedWithoutTheVariableReportTheirChoice) {
  const CoreDecision want = ChooseOpenblasCore(nullptr, DetectCpuFlags());
  for (const char* prog : kPrograms) {
    const ProgramRun r = Version(prog, "");
    ASSERT_TRUE(WIFEXITED(r.status) && WEXITSTATUS(r.status) == 0) << prog << ": " << r.out;
    if (want.value) {
      EXPECT_NE(r.out.find("OPENBLAS_CORETYPE=" + *want.value + " (chosen from the CPU flags)"), std::string::npos)
          << prog << ": " << r.out;
    } else {
      EXPECT_NE(r.out.find("OPENBLAS_CORETYPE unset"), std::string::npos) << prog << ": " << r.out;
    }
    EXPECT_EQ(r.out.find("cannot re-execute"), std::string::npos) << r.out;
    // A value the CPU runs is the caller's business: kept, no re-exec.
    const ProgramRun kept = Version(prog, "OPENBLAS_CORETYPE=Prescott");
    EXPECT_NE(kept.out.find("OPENBLAS_CORETYPE=Prescott (set by the caller)"), std::string::npos)
        << prog << ": " << kept.out;
  }
}

TEST(OpenblasCoreProcess, ABadValueIsReplacedWithOneLineSayingWhy) {
  // Pretend the CPU has AVX2 but no AVX-512 (the hook only removes flags, so
  // this needs a CPU with AVX2); SkylakeX is then the reported bad value.
  if (!DetectCpuFlags().avx2) GTEST_SKIP() << "this CPU has no AVX2";
  for (const char* prog : kPrograms) {
    const ProgramRun r = Version(prog, "E2EAFF_CPU_FLAGS_OVERRIDE=avx2,avx OPENBLAS_CORETYPE=SkylakeX");
    ASSERT_TRUE(WIFEXITED(r.status) && WEXITSTATUS(r.status) == 0) << prog << ": " << r.out;
    EXPECT_NE(r.out.find("OPENBLAS_CORETYPE=SkylakeX needs AVX-512"), std::string::npos) << prog << ": " << r.out;
    EXPECT_NE(r.out.find("OPENBLAS_CORETYPE=Haswell (chosen from the CPU flags, replacing SkylakeX)"),
              std::string::npos)
        << prog << ": " << r.out;
    // Exactly one line of warning.
    size_t lines = 0;
    for (size_t at = r.out.find("needs AVX-512"); at != std::string::npos; at = r.out.find("needs AVX-512", at + 1)) {
      ++lines;
    }
    EXPECT_EQ(lines, 1u) << r.out;
  }
}

int StatusOfChildKilledBy(int sig) {
  const pid_t pid = fork();
  if (pid == 0) {
    signal(sig, SIG_DFL);
    raise(sig);
    _exit(99);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  return status;
}

TEST(ExitStatus, SignalDeathsAreNamed) {
  const std::string ill = DescribeWaitStatus(StatusOfChildKilledBy(SIGILL));
  EXPECT_EQ(ill,
            "was killed by SIGILL (illegal instruction: a CPU feature the binary or OPENBLAS_CORETYPE needs is "
            "missing)");
  EXPECT_NE(DescribeWaitStatus(StatusOfChildKilledBy(SIGKILL)).find("SIGKILL"), std::string::npos);
  EXPECT_NE(DescribeWaitStatus(StatusOfChildKilledBy(SIGSEGV)).find("SIGSEGV (segmentation fault)"),
            std::string::npos);
  const pid_t pid = fork();
  if (pid == 0) _exit(3);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_EQ(DescribeWaitStatus(status), "exited with code 3");
  EXPECT_EQ(DescribeExitCode(132), ill) << "132 = 128 + SIGILL";
  EXPECT_EQ(DescribeExitCode(2), "exited with code 2");
}

TEST(HeapUsage, FollowsAnAllocationAndItsFree) {
  const HeapUsage before = SampleHeapUsage();
  ASSERT_GE(before.in_use_mb, 0);
  ASSERT_GT(before.resident_mb, 0);
  constexpr size_t kBytes = 64u << 20;
  std::unique_ptr<char[]> block(new char[kBytes]);
  std::memset(block.get(), 1, kBytes);  // resident, not only reserved
  const HeapUsage held = SampleHeapUsage();
  EXPECT_NEAR(held.in_use_mb - before.in_use_mb, 64.0, 2.0);
  EXPECT_GT(held.resident_mb - before.resident_mb, 60.0);
  block.reset();
  const HeapUsage after = SampleHeapUsage();
  EXPECT_NEAR(after.in_use_mb, before.in_use_mb, 2.0);
}

TEST(MutexChecks, TheDetectorIsOffUnlessAskedFor) {
  using absl::OnDeadlockCycle;
  EXPECT_EQ(ParseDeadlockDetection(nullptr).mode, OnDeadlockCycle::kIgnore);
  EXPECT_EQ(ParseDeadlockDetection("").mode, OnDeadlockCycle::kIgnore);
  EXPECT_EQ(ParseDeadlockDetection("Off").mode, OnDeadlockCycle::kIgnore);
  EXPECT_EQ(ParseDeadlockDetection("report").mode, OnDeadlockCycle::kReport);
  EXPECT_EQ(ParseDeadlockDetection("ABORT").mode, OnDeadlockCycle::kAbort);
  EXPECT_TRUE(ParseDeadlockDetection("abort").note.empty());
  const DeadlockDetectionDecision bad = ParseDeadlockDetection("sometimes");
  EXPECT_EQ(bad.mode, OnDeadlockCycle::kIgnore);
  EXPECT_NE(bad.note.find("'sometimes'"), std::string::npos) << bad.note;
}

// Takes a then b, then b then a: a cycle in the held-lock graph.
void InvertLockOrder() {
  absl::Mutex a, b;
  a.Lock(); b.Lock(); b.Unlock(); a.Unlock();
  b.Lock(); a.Lock(); a.Unlock(); b.Unlock();
}

TEST(MutexChecksDeathTest, AnInversionAbortsOnlyWhenTheDetectorIsAskedFor) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(
      {
        setenv("E2EAFF_ABSL_DEADLOCK_DETECTION", "abort", 1);
        ConfigureAbslDeadlockDetection();
        InvertLockOrder();
      },
      "Potential Mutex deadlock");
  unsetenv("E2EAFF_ABSL_DEADLOCK_DETECTION");
  ConfigureAbslDeadlockDetection();
  InvertLockOrder();  // would abort under Abseil's default
  SUCCEED();
}

}  // namespace
}  // namespace e2eaff::platform
