# bench: see DESIGN.md "Layout".

# --- geometry (geom branch) ---
add_subdirectory(geometry)

# --- assets (assets engineer) ---
add_subdirectory(assets)

# --- sim (sim engineer) ---
add_subdirectory(sim)
