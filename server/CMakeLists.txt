# The learner server: gRPC services, rollout hub, worker supervision.
e2eaff_library(e2eaff_server
  SOURCES
    admin_service.cc
    asset_store.cc
    learner_service.cc
    metrics_log.cc
    run_config.cc
    rollout_hub.cc
    step_validation.cc
    worker_supervisor.cc
  DEPS e2eaff_rpc e2eaff_proto nlohmann_json::nlohmann_json
       absl::status absl::statusor absl::strings absl::str_format Threads::Threads)
