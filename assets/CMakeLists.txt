# assets: see DESIGN.md "Layout".
