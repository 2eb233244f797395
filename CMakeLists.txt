cmake_minimum_required(VERSION 3.25)
project(e2eaff VERSION 0.1.0 LANGUAGES CXX)

# Simbody 3.7's headers do not compile as C++20 (ambiguous operator== on its
# index types), so the whole tree is C++17.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(E2EAFF_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(E2EAFF_TSAN "Build with ThreadSanitizer (bench/tsan/run_tsan.sh)" OFF)
option(E2EAFF_BUILD_TESTS "Build the test suite" ON)
option(E2EAFF_BUILD_BENCH "Build the benchmarks" ON)
# The fuzz configuration: only the parsers and validators that the libFuzzer
# harnesses of tests/fuzz exercise, instrumented with libFuzzer + ASan + UBSan,
# and the harnesses; no Simbody, no LibTorch, no test suite. Needs clang++
# (bench/fuzz/run_fuzz.sh builds it into build-fuzz/).
option(E2EAFF_FUZZ "Build only the libFuzzer harnesses (requires clang++)" OFF)
# With E2EAFF_FUZZ: also LibTorch, the learner and the query service, for the
# harness of the whole Affordance.Query handler (fuzz_query_handler). Its
# build takes minutes more (the learner under ASan + UBSan).
option(E2EAFF_FUZZ_TORCH "With E2EAFF_FUZZ, also build the LibTorch harnesses" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(E2eaffTargets)

if(E2EAFF_FUZZ)
  find_package(Threads REQUIRED)
  find_package(absl CONFIG REQUIRED)
  find_package(Eigen3 CONFIG REQUIRED)
  find_package(nlohmann_json CONFIG REQUIRED)
  find_package(urdfdom CONFIG REQUIRED)
  find_package(Protobuf REQUIRED)
  find_package(gRPC CONFIG REQUIRED)
  include_directories(${CMAKE_CURRENT_SOURCE_DIR})
  add_subdirectory(proto)
  add_subdirectory(geometry)
  add_subdirectory(assets)
  if(E2EAFF_FUZZ_TORCH)
    find_package(Torch REQUIRED)
    add_subdirectory(rpc)
    add_subdirectory(learner)
  endif()
  add_subdirectory(server)  # its torch-free libraries only (and the query service with E2EAFF_FUZZ_TORCH)
  add_subdirectory(tests/fuzz)
  return()
endif()

find_package(Threads REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Eigen3 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(urdfdom CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(Simbody CONFIG REQUIRED)
find_package(Torch REQUIRED)
# The HTTP front (server/http_dashboard.h): cpp-httplib has only a pkg-config
# file in Debian; prometheus-cpp's core library for the metrics.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(prometheus-cpp CONFIG REQUIRED)
# Mesh import for queries of any common format (cli/mesh_import.h).
find_package(assimp CONFIG REQUIRED)
if(E2EAFF_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  enable_testing()
endif()

configure_file(cmake/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/e2eaff/version.h @ONLY)
include_directories(${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)

# Dependencies point one way (DESIGN.md "Layout"):
#   geometry <- assets <- sim_worker;  geometry <- learner;
#   learner, assets, proto <- server;  geometry, assets, proto <- cli.
add_subdirectory(proto)
add_subdirectory(platform)
add_subdirectory(rpc)
add_subdirectory(geometry)
add_subdirectory(viz)
add_subdirectory(assets)
add_subdirectory(sim_worker)
add_subdirectory(learner)
add_subdirectory(server)
add_subdirectory(cli)
if(E2EAFF_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(E2EAFF_BUILD_TESTS)
  add_subdirectory(tests)
endif()

# `cmake --install build --prefix /opt/e2eaff`: the three entry points, the
# simulator tool and the configuration presets (deploy/ relies on this layout).
install(TARGETS e2eaff-server sim_worker e2eaffctl e2eaff-sim RUNTIME DESTINATION bin)
install(DIRECTORY configs/ DESTINATION share/e2eaff/configs)
