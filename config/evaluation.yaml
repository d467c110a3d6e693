# Checks of a run's bag (humanoid_recording/evaluation.py, scripts/evaluate.py) that are not
# fixed by the task itself. Units: N m, s; a tick is one 500 Hz /actuator_state sample.
torque_quality:
  # Samples in a row a joint's applied torque may lie outside the actuator model's interval at
  # the joint speed and bus recorded with it. 2: the sim clips each 1 ms step at the speed it
  # starts with, so a joint whose speed jumps within the step (struck at touchdown) ends one
  # or two samples outside; a third in a row is a joint held at its back-EMF limit while it
  # speeds up, past what its motor gives at its speed.
  max_ticks_outside_envelope: 2
  # Chatter: a reversal of the tick-to-tick torque change counts when both changes exceed
  # this share of the joint's peak torque.
  reversal_threshold_share: 0.1
  # The bound on any joint's reversals per second over the landing window (null: reported
  # only).
  max_reversals_per_s: null
