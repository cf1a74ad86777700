"""The ROS side of the recorder and the player: message classes, offered QoS, parameter fetching, writer proofs."""
