"""sim_stage: the simulated velocity-servoed axis with a force sensor (plant, sensor, stage node)."""
