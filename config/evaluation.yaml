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
  # this share of the joint's peak torque. 0.05 (1.7 N m on a U10 joint, 6.8 on a knee): above
  # what the 1 kHz joint PD makes of the 2 mrad encoder noise (standing: no reversal above
  # 0.02), below the 0-to-limit switches a chattering joint makes (1.0 of its peak).
  reversal_threshold_share: 0.05
  # The bound on any joint's reversals per second over the 2 s landing window (null: reported
  # only). 3: six in the window; a touchdown and a heel-to-toe rock make a few (closed loop,
  # back flip, front flip and spin at 3 perturbed seeds: at most 1.5 per second), a torque
  # switching tick to tick 250.
  max_reversals_per_s: 3.0
