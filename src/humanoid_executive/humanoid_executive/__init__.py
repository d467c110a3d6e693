"""The graph's executive: the contact-phase state machine and the phase manager node."""
