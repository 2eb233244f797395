# assets: see DESIGN.md "Layout".
find_package(OpenSSL REQUIRED)
find_package(console_bridge CONFIG REQUIRED)
e2eaff_library(e2eaff_assets
  SOURCES
    task_object.cc
    subcategory.cc
    content_hash.cc
    cabinet_generator.cc
    partnet_loader.cc
    catalogue.cc
    canonical_cloud.cc
  DEPS e2eaff_geometry urdfdom::urdfdom_model absl::status absl::statusor absl::strings
       nlohmann_json::nlohmann_json Eigen3::Eigen
  PRIVATE_DEPS OpenSSL::Crypto)

# --- robot model (sim engineer) ---------------------------------------------
e2eaff_library(e2eaff_robot_model
  SOURCES robot_model.cc
  DEPS Eigen3::Eigen)
# --- end robot model ---------------------------------------------------------
