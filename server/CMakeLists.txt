# The learner server: gRPC services, rollout hub, worker supervision.
# AR / MP arithmetic and result tables, shared with e2eaffctl (no LibTorch).
e2eaff_library(e2eaff_eval_metrics
  SOURCES eval_metrics.cc
  DEPS nlohmann_json::nlohmann_json absl::status absl::statusor absl::strings absl::str_format)

# Task names and task lists, shared with e2eaffctl (no LibTorch).
e2eaff_library(e2eaff_task_names
  SOURCES task_names.cc
  DEPS e2eaff_proto nlohmann_json::nlohmann_json absl::status absl::statusor absl::strings)

# Episode diagnostics of the metrics rows, shared with the simulator's tests.
e2eaff_library(e2eaff_episode_diagnostics
  SOURCES episode_diagnostics.cc
  DEPS e2eaff_proto nlohmann_json::nlohmann_json absl::strings)

# The run configuration and the checks of a worker's report (no LibTorch, no
# gRPC services): the fuzz harnesses of tests/fuzz link these alone.
e2eaff_library(e2eaff_run_config
  SOURCES run_config.cc query_options.cc
  DEPS e2eaff_task_names nlohmann_json::nlohmann_json absl::status absl::statusor absl::strings)
e2eaff_library(e2eaff_step_validation
  SOURCES step_validation.cc
  DEPS e2eaff_proto absl::status absl::strings)
e2eaff_library(e2eaff_query_validation
  SOURCES query_validation.cc
  DEPS e2eaff_task_names e2eaff_geometry e2eaff_proto absl::status absl::statusor absl::strings)

# The fuzz configuration (E2EAFF_FUZZ) stops here: the rest needs LibTorch.
if(E2EAFF_FUZZ)
  return()
endif()

e2eaff_library(e2eaff_server
  SOURCES
    admin_service.cc
    evaluation_backend.cc
    export_mode.cc
    affordance_service.cc
    asset_store.cc
    learner_service.cc
    metrics_log.cc
    query_batcher.cc
    rollout_hub.cc rollout_schedule.cc
    server_app.cc
    trainer_backend.cc
    worker_supervisor.cc
  DEPS e2eaff_eval_metrics e2eaff_episode_diagnostics e2eaff_task_names e2eaff_sim_config e2eaff_rpc e2eaff_proto e2eaff_learner e2eaff_assets e2eaff_robot_model
       e2eaff_run_config e2eaff_step_validation e2eaff_query_validation
       gRPC::grpc++_reflection nlohmann_json::nlohmann_json
       absl::status absl::statusor absl::strings absl::str_format Threads::Threads)

e2eaff_executable(e2eaff-server SOURCES server_main.cc DEPS e2eaff_server e2eaff_platform CLI11::CLI11)
