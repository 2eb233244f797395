# bench: see DESIGN.md "Layout".

# --- assets (assets engineer) ---
add_subdirectory(assets)
