# Helpers that give every project target the same warnings and sanitizer flags.

set(E2EAFF_WARNINGS -Wall -Wextra -Wno-unused-parameter)
if(E2EAFF_SANITIZE)
  set(E2EAFF_SAN_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_compile_options(${E2EAFF_SAN_FLAGS})
  add_link_options(${E2EAFF_SAN_FLAGS})
endif()
# ThreadSanitizer (bench/tsan/run_tsan.sh): project code only. The Debian
# libraries (gRPC, LibTorch, OpenMP) are not instrumented, so TSan cannot see
# their synchronisation; bench/tsan/classify_reports.py sorts its reports by
# whose code made the accesses (docs/RELIABILITY.md, "ThreadSanitizer").
if(E2EAFF_TSAN)
  if(E2EAFF_SANITIZE)
    message(FATAL_ERROR "E2EAFF_TSAN and E2EAFF_SANITIZE cannot be combined (ASan and TSan exclude each other)")
  endif()
  set(E2EAFF_TSAN_FLAGS -fsanitize=thread -fno-omit-frame-pointer -g)
  add_compile_options(${E2EAFF_TSAN_FLAGS})
  add_link_options(-fsanitize=thread)
endif()
# The fuzz configuration: every project object gets libFuzzer's coverage
# instrumentation and ASan + UBSan (UB aborts, so the fuzzer reports it as a
# crash); e2eaff_fuzzer() links the libFuzzer driver into each harness.
if(E2EAFF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "E2EAFF_FUZZ=ON needs clang++ (libFuzzer), e.g. CXX=clang++ CC=clang; "
                        "this is ${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER}")
  endif()
  set(E2EAFF_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                        -fno-omit-frame-pointer -g)
  add_compile_options(${E2EAFF_FUZZ_FLAGS})
  add_link_options(-fsanitize=address,undefined)
endif()

# e2eaff_library(NAME SOURCES ... DEPS ...): a static library of project code.
function(e2eaff_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${E2EAFF_WARNINGS})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()

# e2eaff_executable(NAME SOURCES ... DEPS ...)
function(e2eaff_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${E2EAFF_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
endfunction()

# e2eaff_test(NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s]): one GoogleTest
# executable registered as one CTest test (per-binary keeps LibTorch's 0.5 s
# start-up cost to once per binary instead of once per test case).
function(e2eaff_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${E2EAFF_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  add_test(NAME ${name} COMMAND ${name} --gtest_brief=1)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  # Under ThreadSanitizer every process runs 5-15x slower: the tests scale
  # their waits and the tiny run's worker timeout by E2EAFF_TEST_TIME_SCALE.
  set(time_scale 1)
  if(E2EAFF_TSAN)
    set(time_scale 10)
  endif()
  math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${time_scale}")
  set_tests_properties(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
    ENVIRONMENT "E2EAFF_SOURCE_DIR=${CMAKE_SOURCE_DIR};E2EAFF_BINARY_DIR=${CMAKE_BINARY_DIR};OPENBLAS_NUM_THREADS=1;E2EAFF_TEST_TIME_SCALE=${time_scale}"
    LABELS "${ARG_LABELS}")
endfunction()

# e2eaff_fuzzer(NAME ENTRY FUNCTION DEPS ...): a libFuzzer executable whose
# LLVMFuzzerTestOneInput calls e2eaff::fuzz::FUNCTION (tests/fuzz/fuzz_target.h).
function(e2eaff_fuzzer name)
  cmake_parse_arguments(ARG "" "ENTRY" "DEPS" ${ARGN})
  add_executable(${name} ${CMAKE_SOURCE_DIR}/tests/fuzz/libfuzzer_main.cc)
  target_compile_options(${name} PRIVATE ${E2EAFF_WARNINGS})
  target_compile_definitions(${name} PRIVATE E2EAFF_FUZZ_ENTRY=${ARG_ENTRY})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()
