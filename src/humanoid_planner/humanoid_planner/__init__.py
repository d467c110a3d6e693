"""AAKD and KD kino-dynamic planners and the plan_motion service."""
