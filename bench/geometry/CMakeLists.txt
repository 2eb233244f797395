e2eaff_executable(geometry_bench SOURCES geometry_bench.cc DEPS e2eaff_geometry)
e2eaff_executable(viz_bench SOURCES viz_bench.cc DEPS e2eaff_viz)
