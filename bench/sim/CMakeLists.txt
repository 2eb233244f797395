# Simulation benchmark (sim engineer): control steps per second per task,
# one env on one thread and E envs on a Stepper; physics vs per-step outputs.
e2eaff_executable(sim_bench SOURCES sim_bench.cc DEPS e2eaff_sim)
# Success table of the scripted controllers on generated cabinets, per seed.
e2eaff_executable(script_sweep SOURCES script_sweep.cc DEPS e2eaff_sim e2eaff_assets)
# Whether a closed, still grasp holds an opened door against its spring.
e2eaff_executable(grasp_hold SOURCES grasp_hold.cc DEPS e2eaff_sim)
