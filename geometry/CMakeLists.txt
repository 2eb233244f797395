# geometry: see DESIGN.md "Layout".
