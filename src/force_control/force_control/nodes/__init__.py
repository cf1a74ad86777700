"""The ROS nodes: thin shells that decode, call the core, encode and publish."""
