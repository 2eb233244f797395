# sim_worker: see DESIGN.md "Layout".
