# bench: see DESIGN.md "Layout".

# --- geometry (geom branch) ---
add_subdirectory(geometry)

# --- learner (learner branch) ---
add_subdirectory(learner)
