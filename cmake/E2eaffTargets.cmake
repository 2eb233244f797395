# Helpers that give every project target the same warnings and sanitizer flags.

set(E2EAFF_WARNINGS -Wall -Wextra -Wno-unused-parameter)
if(E2EAFF_SANITIZE)
  set(E2EAFF_SAN_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_compile_options(${E2EAFF_SAN_FLAGS})
  add_link_options(${E2EAFF_SAN_FLAGS})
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
  set_tests_properties(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
    ENVIRONMENT "E2EAFF_SOURCE_DIR=${CMAKE_SOURCE_DIR};E2EAFF_BINARY_DIR=${CMAKE_BINARY_DIR};OPENBLAS_NUM_THREADS=1"
    LABELS "${ARG_LABELS}")
endfunction()
