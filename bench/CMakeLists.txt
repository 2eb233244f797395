# bench: see DESIGN.md "Layout".
add_subdirectory(learner)
