// Fuzz targets: one entry function per parser or validator that takes bytes
// from outside the process. Each is called by a libFuzzer executable in the
// fuzz configuration (E2EAFF_FUZZ=ON, clang, ASan + UBSan; libfuzzer_main.cc)
// and by fuzz_corpus_test, which replays the committed corpus
// (tests/fuzz/corpus/<name>/) through the same functions in the normal build.
//
// Contract of every target: any input is acceptable; the function returns 0
// and never throws. The code under test may reject the input with a Status;
// a target aborts (FuzzCheck) only when an accepted input breaks a promise
// of that code's contract (e.g. a parsed mesh with an index out of range), so
// a crash, a sanitizer report or a FuzzCheck failure is always a bug.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace e2eaff::fuzz {

using FuzzEntry = int (*)(const uint8_t* data, size_t size);

struct FuzzTarget {
  const char* name;  // also the corpus directory tests/fuzz/corpus/<name>
  FuzzEntry entry;
};

// geometry::ParseObj, then FormatObj and ParseObj again (obj_reader_target.cc).
int ObjReaderTarget(const uint8_t* data, size_t size);
// geometry::ParsePly (ascii and binary_little_endian; ply_reader_target.cc).
int PlyReaderTarget(const uint8_t* data, size_t size);
// assets::LoadPartNetObject on the bytes as mobility.urdf in an object
// directory with fixed small meshes (partnet_urdf_target.cc).
int PartNetUrdfTarget(const uint8_t* data, size_t size);
// geometry::ParsePcd, then an ascii rewrite parsed again (pcd_reader_target.cc).
int PcdReaderTarget(const uint8_t* data, size_t size);
// server::ApplyOverride + RunConfigFromJson on JSON text (run_config_target.cc).
int RunConfigTarget(const uint8_t* data, size_t size);
// server::ValidateEnvStep on a serialized v1::WorkerStep (worker_step_target.cc).
int WorkerStepTarget(const uint8_t* data, size_t size);
// server::ValidateQueryRequest on a serialized v1::QueryRequest (query_request_target.cc).
int QueryRequestTarget(const uint8_t* data, size_t size);

// The whole Affordance.Query handler on a serialized v1::QueryRequest: the
// batcher and an untrained CP's forward pass (query_handler_target.cc; needs
// LibTorch, so it lives in e2eaff_fuzz_torch_targets).
int QueryHandlerTarget(const uint8_t* data, size_t size);

// Every torch-free target above, by corpus name.
const std::vector<FuzzTarget>& AllFuzzTargets();
// The targets that need LibTorch (QueryHandlerTarget), by corpus name.
const std::vector<FuzzTarget>& TorchFuzzTargets();

// Prints "fuzz check failed: <what>" to stderr and aborts when !ok.
void FuzzCheck(bool ok, const std::string& what);

}  // namespace e2eaff::fuzz
