# sim_worker: see DESIGN.md "Layout".
# e2eaff_sim: Simbody environments, tasks, contact, stepper (no gRPC, no LibTorch).
set(E2EAFF_SIM_DEPS e2eaff_sim_config e2eaff_assets e2eaff_robot_model e2eaff_geometry
    SimTKsimbody SimTKmath SimTKcommon
    urdfdom::urdfdom_model absl::status absl::statusor absl::strings
    nlohmann_json::nlohmann_json Eigen3::Eigen Threads::Threads)
# e2eaff_sim_config: the environment spec alone (no Simbody), so the server
# can validate and resolve it before any worker sees it.
e2eaff_library(e2eaff_sim_config
  SOURCES config.cc
  DEPS absl::status absl::statusor absl::strings nlohmann_json::nlohmann_json)
e2eaff_library(e2eaff_sim
  SOURCES collision.cc task.cc env.cc stepper.cc controllers.cc demo_starts.cc
          builtin_objects.cc episode.cc
  DEPS ${E2EAFF_SIM_DEPS})

# e2eaff-sim: episodes and rendering from the command line.
e2eaff_executable(e2eaff-sim
  SOURCES sim_tool.cc render.cc
  DEPS e2eaff_sim e2eaff_viz CLI11::CLI11 absl::str_format)

# Debian's Simbody 3.7 is built without NDEBUG, and NDEBUG changes the layout
# of SimTK::CacheEntryInfo (SimTKcommon/internal/StateImpl.h): a file that
# includes Simbody.h with -DNDEBUG gets inline State code that crashes inside
# the library (ODR violation). Compile the Simbody translation unit without it.
set_source_files_properties(env.cc PROPERTIES COMPILE_OPTIONS "-UNDEBUG")

# The worker executable: the network loop around the environments.
e2eaff_library(e2eaff_worker
  SOURCES asset_cache.cc worker_client.cc sim_env_runner.cc
  DEPS e2eaff_sim e2eaff_assets e2eaff_rpc e2eaff_proto)
e2eaff_executable(sim_worker SOURCES worker_main.cc DEPS e2eaff_worker e2eaff_platform CLI11::CLI11)
