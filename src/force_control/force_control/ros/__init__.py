"""ROS plumbing the nodes share: the hot wait loop, raw CDR, parameter binding, diagnostics, scheduling."""
