# server: see DESIGN.md "Layout".
