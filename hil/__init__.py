"""hil: the only package that wires processes together (scenarios, runners, reports, CLI)."""
