e2eaff_test(viz_test
  SOURCES viz_test.cc
  DEPS e2eaff_viz ZLIB::ZLIB
  TIMEOUT 120)
