"""force_control: Roy & Whitcomb implicit force control (laws, references, tools, nodes)."""
