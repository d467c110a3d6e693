"""Whole-body impulse control and the contact-phase state machine."""
