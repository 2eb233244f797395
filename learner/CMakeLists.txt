# learner: see DESIGN.md "Layout". Torch is a PUBLIC dependency only because
# the internal headers (networks.h, ppo.h, point_ops.h) used by tests and
# benches include it; trainer.h, config.h, observation.h, contact_buffer.h and
# checkpoint_file.h are torch-free.
# The checkpoint container alone, for tools that read checkpoint files
# without torch (e2eaffctl eval reads a policy export's embedded run files).
e2eaff_library(e2eaff_checkpoint_file
  SOURCES checkpoint_file.cc
  DEPS absl::status absl::statusor absl::strings absl::str_format)

e2eaff_library(e2eaff_learner
  SOURCES config.cc observation.cc contact_buffer.cc
          point_ops.cc point_index.cc point_mlp_pool.cc networks.cc ppo.cc rollout_storage.cc demo_replay.cc
          trainer.cc trainer_update.cc trainer_checkpoint.cc trainer_query.cc policy_export.cc
  DEPS e2eaff_checkpoint_file e2eaff_geometry absl::status absl::statusor absl::strings absl::str_format Eigen3::Eigen nlohmann_json::nlohmann_json torch)
# The index loops promise the scalar definitions' results bit for bit: no
# fused multiply-add in their distances (point_index.h).
set_source_files_properties(point_index.cc PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
