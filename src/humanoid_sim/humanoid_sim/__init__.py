"""MuJoCo simulator node with the actuator/battery model at every physics step."""
