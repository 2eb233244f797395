e2eaff_test(assets_test
  SOURCES generator_test.cc loader_test.cc catalogue_test.cc canonical_cloud_test.cc
  DEPS e2eaff_assets e2eaff_geometry
  LABELS assets
  TIMEOUT 300)
target_compile_definitions(assets_test PRIVATE E2EAFF_SOURCE_DIR_DEFAULT="${CMAKE_SOURCE_DIR}")
