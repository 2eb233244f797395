# learner: see DESIGN.md "Layout".
