"""The pure controller: the laws, the references, the safety core and the metrics (no ROS)."""
