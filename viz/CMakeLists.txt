# viz: images, PNG, a small CPU renderer, colour maps, text, plots.
# Depends on geometry + zlib.
e2eaff_library(e2eaff_viz
  SOURCES
    camera.cc
    cloud_picture.cc
    colormap.cc
    draw.cc
    image.cc
    plot.cc
    png.cc
    render.cc
  DEPS e2eaff_geometry ZLIB::ZLIB absl::status absl::statusor absl::strings)
