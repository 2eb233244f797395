// libFuzzer's entry point for one fuzz target, chosen at compile time by
// E2EAFF_FUZZ_ENTRY (the function's name in e2eaff::fuzz; see
// cmake/E2eaffTargets.cmake e2eaff_fuzzer()).
#include <cstddef>
#include <cstdint>

#include "tests/fuzz/fuzz_target.h"

#ifndef E2EAFF_FUZZ_ENTRY
#error "E2EAFF_FUZZ_ENTRY must name a target of tests/fuzz/fuzz_target.h"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return e2eaff::fuzz::E2EAFF_FUZZ_ENTRY(data, size);
}
