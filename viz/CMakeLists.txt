# viz: images, PNG, a small CPU renderer, colour maps, text, plots.
# Depends on geometry + zlib.
e2eaff_library(e2eaff_viz
  SOURCES
    headers_check.cc
  DEPS e2eaff_geometry ZLIB::ZLIB)
