# The learner server: gRPC services, rollout hub, worker supervision.
# AR / MP arithmetic and result tables, shared with e2eaffctl (no LibTorch).
e2eaff_library(e2eaff_eval_metrics
  SOURCES eval_metrics.cc seed_statistics.cc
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

# The fuzz configuration (E2EAFF_FUZZ) stops here: the rest needs LibTorch,
# and with E2EAFF_FUZZ_TORCH only the query service is built.
if(E2EAFF_FUZZ AND NOT E2EAFF_FUZZ_TORCH)
  return()
endif()

# The Affordance service and its batcher (the fuzz harness of the whole
# Query handler links these alone).
e2eaff_library(e2eaff_query_service
  SOURCES affordance_service.cc query_batcher.cc
  DEPS e2eaff_learner e2eaff_rpc e2eaff_run_config e2eaff_query_validation e2eaff_proto gRPC::grpc++
       absl::status absl::statusor absl::strings)

if(E2EAFF_FUZZ)
  return()
endif()

e2eaff_library(e2eaff_server
  SOURCES
    admin_service.cc
    evaluation_backend.cc
    export_mode.cc
    asset_store.cc
    learner_service.cc
    metrics_log.cc
    rollout_hub.cc rollout_schedule.cc
    server_app.cc
    trainer_backend.cc
    worker_supervisor.cc
  DEPS e2eaff_http e2eaff_query_service e2eaff_eval_metrics e2eaff_episode_diagnostics e2eaff_task_names e2eaff_sim_config e2eaff_rpc e2eaff_proto e2eaff_learner e2eaff_assets e2eaff_robot_model
       e2eaff_run_config e2eaff_step_validation e2eaff_query_validation e2eaff_platform
       gRPC::grpc++_reflection nlohmann_json::nlohmann_json
       absl::status absl::statusor absl::strings absl::str_format Threads::Threads)

e2eaff_executable(e2eaff-server SOURCES server_main.cc DEPS e2eaff_server e2eaff_platform CLI11::CLI11)

# The dashboard page and its vendored libraries (npm ci --prefix dashboard),
# compiled into the server: cmake/EmbedFiles.cmake, server/dashboard_assets.h.
set(E2EAFF_DASHBOARD_DIR ${CMAKE_SOURCE_DIR}/dashboard)
set(vendor ${E2EAFF_DASHBOARD_DIR}/node_modules)
set(dashboard_assets
  "${E2EAFF_DASHBOARD_DIR}/index.html|/"
  "${E2EAFF_DASHBOARD_DIR}/app.js|/static/app.js"
  "${E2EAFF_DASHBOARD_DIR}/style.css|/static/style.css"
  "${vendor}/uplot/dist/uPlot.iife.min.js|/static/uPlot.iife.min.js"
  "${vendor}/uplot/dist/uPlot.min.css|/static/uPlot.min.css"
  "${vendor}/uplot/LICENSE|/static/licenses/uplot.txt"
  "${vendor}/three/build/three.module.js|/static/three.module.js"
  "${vendor}/three/build/three.core.js|/static/three.core.js"
  "${vendor}/three/examples/jsm/controls/OrbitControls.js|/static/OrbitControls.js"
  "${vendor}/three/LICENSE|/static/licenses/three.txt")
set(dashboard_sources "")
foreach(entry IN LISTS dashboard_assets)
  string(REPLACE "|" ";" parts "${entry}")
  list(GET parts 0 src)
  if(NOT EXISTS "${src}")
    message(FATAL_ERROR "dashboard asset ${src} is missing: run 'npm ci --prefix dashboard' "
                        "(scripts/install-deps.sh does it)")
  endif()
  list(APPEND dashboard_sources "${src}")
endforeach()
string(REPLACE ";" "\n" manifest "${dashboard_assets}")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.txt "${manifest}\n")
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cc
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cc
          -DMANIFEST=${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.txt -P ${CMAKE_SOURCE_DIR}/cmake/EmbedFiles.cmake
  DEPENDS ${dashboard_sources} ${CMAKE_SOURCE_DIR}/cmake/EmbedFiles.cmake ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.txt
  COMMENT "Embedding the dashboard page and its vendored libraries"
  VERBATIM)

# The HTTP front: dashboard page, JSON API, Prometheus metrics.
e2eaff_library(e2eaff_http
  SOURCES http_dashboard.cc server_metrics.cc metrics_series.cc ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cc
  DEPS e2eaff_rpc e2eaff_proto PkgConfig::HTTPLIB prometheus-cpp::core protobuf::libprotobuf
       nlohmann_json::nlohmann_json absl::status absl::statusor absl::strings)
