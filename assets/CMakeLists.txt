# assets: see DESIGN.md "Layout".

# --- robot model (sim engineer) ---------------------------------------------
e2eaff_library(e2eaff_robot_model
  SOURCES robot_model.cc
  DEPS Eigen3::Eigen)
# --- end robot model ---------------------------------------------------------
