# Fuzz targets (fuzz_target.h). The normal build replays the committed corpus
# through them in fuzz_corpus_test; the fuzz configuration (E2EAFF_FUZZ=ON,
# clang) builds one libFuzzer executable per target: fuzz_<name>.
e2eaff_library(e2eaff_fuzz_targets
  SOURCES
    fuzz_targets.cc
    obj_reader_target.cc
    ply_reader_target.cc
    pcd_reader_target.cc
    partnet_urdf_target.cc
    run_config_target.cc
    worker_step_target.cc
    query_request_target.cc
  DEPS e2eaff_geometry e2eaff_assets e2eaff_run_config e2eaff_step_validation e2eaff_query_validation e2eaff_proto
       absl::status absl::statusor absl::strings nlohmann_json::nlohmann_json)

# The harness of the whole Query handler needs LibTorch: in the normal build,
# and in the fuzz configuration with E2EAFF_FUZZ_TORCH.
if(TARGET e2eaff_query_service)
  e2eaff_library(e2eaff_fuzz_torch_targets
    SOURCES query_handler_target.cc
    DEPS e2eaff_fuzz_targets e2eaff_query_service e2eaff_learner gRPC::grpc++)
endif()

if(E2EAFF_FUZZ)
  if(TARGET e2eaff_fuzz_torch_targets)
    e2eaff_fuzzer(fuzz_query_handler ENTRY QueryHandlerTarget DEPS e2eaff_fuzz_torch_targets)
  endif()
  e2eaff_fuzzer(fuzz_obj_reader ENTRY ObjReaderTarget DEPS e2eaff_fuzz_targets)
  e2eaff_fuzzer(fuzz_ply_reader ENTRY PlyReaderTarget DEPS e2eaff_fuzz_targets)
  e2eaff_fuzzer(fuzz_pcd_reader ENTRY PcdReaderTarget DEPS e2eaff_fuzz_targets)
  e2eaff_fuzzer(fuzz_partnet_urdf ENTRY PartNetUrdfTarget DEPS e2eaff_fuzz_targets)
  e2eaff_fuzzer(fuzz_run_config ENTRY RunConfigTarget DEPS e2eaff_fuzz_targets)
  e2eaff_fuzzer(fuzz_worker_step ENTRY WorkerStepTarget DEPS e2eaff_fuzz_targets)
  e2eaff_fuzzer(fuzz_query_request ENTRY QueryRequestTarget DEPS e2eaff_fuzz_targets)
else()
  e2eaff_test(fuzz_corpus_test
    SOURCES fuzz_corpus_test.cc
    DEPS e2eaff_fuzz_targets e2eaff_fuzz_torch_targets
    LABELS fuzz
    TIMEOUT 60)
  target_compile_definitions(fuzz_corpus_test PRIVATE E2EAFF_SOURCE_DIR_DEFAULT="${CMAKE_SOURCE_DIR}")
endif()
if(TARGET fuzz_corpus_test)
  # Under E2EAFF_SANITIZE: the third-party leaks of lsan_suppressions.txt.
  set_property(TEST fuzz_corpus_test APPEND PROPERTY ENVIRONMENT
    "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan_suppressions.txt")
endif()
