# cli: see DESIGN.md "Layout".
