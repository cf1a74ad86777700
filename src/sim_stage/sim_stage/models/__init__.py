"""The simulated axis: plant and sensor models (pure)."""
