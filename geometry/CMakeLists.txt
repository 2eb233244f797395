# geometry: see DESIGN.md "Layout". Depends on Eigen + absl only.
e2eaff_library(e2eaff_geometry
  SOURCES
    headers_check.cc
  DEPS Eigen3::Eigen absl::status absl::statusor absl::strings)
