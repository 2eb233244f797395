// Choosing OpenBLAS's kernel family (OPENBLAS_CORETYPE) before OpenBLAS
// initialises, for e2eaff-server, sim_worker and e2eaffctl.
//
// Why: Debian's OpenBLAS (DYNAMIC_ARCH) reads OPENBLAS_CORETYPE once, in a
// library constructor that runs before main(). Unset, it detects the CPU
// itself and on some virtual CPUs falls back to SSE3 "Prescott" kernels, 4-8x
// slower; set to a family the CPU cannot run (SkylakeX on an AVX2-only CPU)
// it dies with SIGILL at the first BLAS call. So the decision has to be made
// before the process is loaded: EnsureOpenblasCoretype sets the variable and
// re-executes the program (execv /proc/self/exe, same argv) when it had to
// change it.
//
// Contract:
//  - ChooseOpenblasCore is the pure decision: unset or empty -> SkylakeX with
//    avx512f, Haswell with avx2, else left unset (OpenBLAS's own detection);
//    a family whose instructions the CPU lacks (SkylakeX / Cooperlake /
//    SapphireRapids without avx512f, Haswell / Zen / Excavator without avx2,
//    Sandybridge / Bulldozer / Piledriver / Steamroller without avx) is
//    replaced by the best family the CPU runs (or unset when none fits), with
//    a one-line note saying what and why; any other value (a family the CPU
//    runs, a name this list does not know) is kept. Names compare
//    case-insensitively, as OpenBLAS does.
//  - EnsureOpenblasCoretype(argv) at the top of main(): applies the decision;
//    when the variable changes it re-executes the program once (guarded by
//    E2EAFF_OPENBLAS_REEXEC=<pid>: execv keeps the pid, children get their own
//    check). Prints nothing unless it replaced a bad value (one line on
//    stderr). If execv fails the program goes on with what it has.
//  - Test hook: E2EAFF_CPU_FLAGS_OVERRIDE="avx2" (a comma list of avx512f,
//    avx2, avx, or "none") makes the decision see only those flags, never
//    more than the CPU has, so it cannot choose a family the CPU lacks.
//  - OpenblasCoreReport() says what the process runs with and who chose it
//    ("OPENBLAS_CORETYPE=Haswell (chosen from the CPU flags)"); the three
//    programs print it with --version.
// Threading: call EnsureOpenblasCoretype before any thread starts (it may
// replace the process image).
#pragma once

#include <optional>
#include <string>

namespace e2eaff::platform {

struct CpuFlags {
  bool avx512f = false;
  bool avx2 = false;
  bool avx = false;
};

// The running CPU's flags (cpuid via __builtin_cpu_supports), less any that
// E2EAFF_CPU_FLAGS_OVERRIDE leaves out.
CpuFlags DetectCpuFlags();

struct CoreDecision {
  // The value OPENBLAS_CORETYPE should have; nullopt: unset.
  std::optional<std::string> value;
  bool changed = false;  // differs from `current`
  std::string note;      // non-empty only when a bad value was replaced
};

// current: the variable's value, nullptr when unset.
CoreDecision ChooseOpenblasCore(const char* current, const CpuFlags& flags);

void EnsureOpenblasCoretype(char** argv);

std::string OpenblasCoreReport();

}  // namespace e2eaff::platform
