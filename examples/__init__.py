"""Worked examples: environments and recorders a user would write for their own system."""
