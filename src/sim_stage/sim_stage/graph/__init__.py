"""The node graph as processes or composed: the spec, the supervisor, force_graph."""
