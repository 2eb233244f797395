#include "platform/openblas_core.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace e2eaff::platform {

namespace {

constexpr char kMarker[] = "E2EAFF_OPENBLAS_REEXEC";
constexpr char kOriginal[] = "E2EAFF_OPENBLAS_ORIGINAL";  // what the caller had, for the report
constexpr char kUnset[] = "(unset)";

// The instruction set a kernel family needs, for the families that need more
// than SSE (OpenBLAS's names, lower case).
enum class Needs { kNothingKnown, kAvx, kAvx2, kAvx512 };

Needs NeedsOf(const std::string& lower) {
  if (lower == "skylakex" || lower == "cooperlake" || lower == "sapphirerapids") return Needs::kAvx512;
  if (lower == "haswell" || lower == "zen" || lower == "excavator") return Needs::kAvx2;
  if (lower == "sandybridge" || lower == "bulldozer" || lower == "piledriver" || lower == "steamroller") {
    return Needs::kAvx;
  }
  return Needs::kNothingKnown;
}

const char* NeedName(Needs n) {
  switch (n) {
    case Needs::kAvx512: return "AVX-512 (avx512f)";
    case Needs::kAvx2: return "AVX2";
    case Needs::kAvx: return "AVX";
    default: return "";
  }
}

bool Has(const CpuFlags& f, Needs n) {
  switch (n) {
    case Needs::kAvx512: return f.avx512f;
    case Needs::kAvx2: return f.avx2;
    case Needs::kAvx: return f.avx;
    default: return true;
  }
}

// The fastest family this project picks for the CPU; nullopt: leave it to
// OpenBLAS (no AVX2: its own detection is as good as a guess).
std::optional<std::string> Best(const CpuFlags& f) {
  if (f.avx512f) return std::string("SkylakeX");
  if (f.avx2) return std::string("Haswell");
  return std::nullopt;
}

}  // namespace

CpuFlags DetectCpuFlags() {
  CpuFlags f;
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();
  f.avx512f = __builtin_cpu_supports("avx512f");
  f.avx2 = __builtin_cpu_supports("avx2");
  f.avx = __builtin_cpu_supports("avx");
#endif
  if (const char* o = std::getenv("E2EAFF_CPU_FLAGS_OVERRIDE"); o != nullptr) {
    CpuFlags only;
    for (absl::string_view name : absl::StrSplit(o, ',', absl::SkipWhitespace())) {
      const std::string n = absl::AsciiStrToLower(absl::StripAsciiWhitespace(name));
      if (n == "avx512f") only.avx512f = true;
      if (n == "avx2") only.avx2 = true;
      if (n == "avx") only.avx = true;
    }
    // Only ever fewer flags than the CPU has: the hook cannot cause a SIGILL.
    f.avx512f &= only.avx512f;
    f.avx2 &= only.avx2;
    f.avx &= only.avx;
  }
  return f;
}

CoreDecision ChooseOpenblasCore(const char* current, const CpuFlags& flags) {
  CoreDecision d;
  if (current == nullptr || *current == '\0') {
    d.value = Best(flags);
    d.changed = d.value.has_value();
    return d;
  }
  d.value = std::string(current);
  const Needs needs = NeedsOf(absl::AsciiStrToLower(current));
  if (Has(flags, needs)) return d;
  d.value = Best(flags);
  d.changed = true;
  d.note = absl::StrCat("OPENBLAS_CORETYPE=", current, " needs ", NeedName(needs),
                        ", which this CPU lacks (it would die with SIGILL); using ",
                        d.value ? absl::StrCat("OPENBLAS_CORETYPE=", *d.value)
                                : std::string("OpenBLAS's own CPU detection"),
                        " instead");
  return d;
}

void EnsureOpenblasCoretype(char** argv) {
  const std::string me = std::to_string(getpid());
  if (const char* m = std::getenv(kMarker); m != nullptr && me == m) return;  // this process already decided
  const char* current = std::getenv("OPENBLAS_CORETYPE");
  const CoreDecision d = ChooseOpenblasCore(current, DetectCpuFlags());
  if (!d.changed) return;
  if (!d.note.empty()) std::fprintf(stderr, "%s: %s\n", argv[0], d.note.c_str());
  setenv(kOriginal, current ? current : kUnset, 1);
  if (d.value) {
    setenv("OPENBLAS_CORETYPE", d.value->c_str(), 1);
  } else {
    unsetenv("OPENBLAS_CORETYPE");
  }
  setenv(kMarker, me.c_str(), 1);
  execv("/proc/self/exe", argv);
  // Still here: OpenBLAS runs with what it found at load time.
  std::fprintf(stderr, "%s: cannot re-execute to apply OPENBLAS_CORETYPE (%s); continuing\n", argv[0],
               std::strerror(errno));
}

std::string OpenblasCoreReport() {
  const char* v = std::getenv("OPENBLAS_CORETYPE");
  const char* m = std::getenv(kMarker);
  const bool ours = m != nullptr && std::to_string(getpid()) == m;
  const std::string value = v ? absl::StrCat("OPENBLAS_CORETYPE=", v) : "OPENBLAS_CORETYPE unset";
  if (!ours) {
    return absl::StrCat(value, v ? " (set by the caller)" : " (OpenBLAS detects the CPU itself)");
  }
  const char* orig = std::getenv(kOriginal);
  if (orig == nullptr || std::strcmp(orig, kUnset) == 0) return absl::StrCat(value, " (chosen from the CPU flags)");
  return absl::StrCat(value, " (chosen from the CPU flags, replacing ", orig, ")");
}

}  // namespace e2eaff::platform
