// E2EAFF_VECTOR_CLONES: put before a function definition whose loops should
// get AVX-512 and AVX2 clones besides the baseline x86-64 build, the one a
// CPU can run picked at load time (torch's own kernels dispatch the same
// way). Only for loops whose result does not depend on the clone: compile
// the file with -ffp-contract=off where results must be bit-equal across
// CPUs (learner/point_index.cc).
//
// Empty under a sanitizer: the clones' ifunc resolver runs during
// relocation, before the sanitizer's runtime is up, and its instrumented
// entry crashes the program at load (TSan: SIGSEGV in the resolver before
// main; docs/RELIABILITY.md, "ThreadSanitizer").
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__) && \
    !defined(__SANITIZE_ADDRESS__)
#define E2EAFF_VECTOR_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define E2EAFF_VECTOR_CLONES
#endif
