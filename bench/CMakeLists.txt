# bench: see DESIGN.md "Layout".

# --- geometry (geom branch) ---
add_subdirectory(geometry)
