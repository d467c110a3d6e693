"""Landing MPC on the lumped-mass model, OSQP."""
