# bench: see DESIGN.md "Layout".
