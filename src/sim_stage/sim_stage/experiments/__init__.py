"""Named experiments: the YAML schema, the offline and ROS backends, claims and the report."""
