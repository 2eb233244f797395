e2eaff_test(geometry_test
  SOURCES
    mesh_test.cc
    obj_io_test.cc
    pcd_io_test.cc
    ply_io_test.cc
    sampling_fps_test.cc
    hull_visibility_test.cc
    radius_transform_test.cc
  DEPS e2eaff_geometry
  TIMEOUT 120)
