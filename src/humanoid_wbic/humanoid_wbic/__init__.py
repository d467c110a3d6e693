"""Whole-body impulse control (the controller, its tasks and its node)."""
