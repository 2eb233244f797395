# geometry: see DESIGN.md "Layout". Depends on Eigen + absl only.
e2eaff_library(e2eaff_geometry
  SOURCES
    convex_hull.cc
    fps.cc
    mesh.cc
    obj_io.cc
    pcd_io.cc
    ply_io.cc
    radius_count.cc
    sampling.cc
    transform.cc
    visibility.cc
  DEPS Eigen3::Eigen absl::status absl::statusor absl::strings)
# FPS and radius counts promise bit-identical float distances between their
# fast and reference variants and across platforms: no FMA contraction.
set_source_files_properties(fps.cc radius_count.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
