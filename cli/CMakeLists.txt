# cli: see DESIGN.md "Layout". One file per subcommand family, registered from
# main.cc (cli/command.h).
e2eaff_executable(e2eaffctl
  SOURCES
    main.cc
    dataset_command.cc
    admin_command.cc
    eval_command.cc
    export_command.cc
    experiment_command.cc
    local_runs.cc
    client_options.cc
    map_picture.cc
    query_command.cc
    mesh_import.cc
    plot_command.cc
    render_command.cc
  DEPS e2eaff_checkpoint_file e2eaff_platform e2eaff_eval_metrics e2eaff_task_names e2eaff_viz e2eaff_rpc e2eaff_proto e2eaff_assets e2eaff_geometry CLI11::CLI11 nlohmann_json::nlohmann_json absl::strings absl::str_format
       assimp::assimp)
