"""The run report's parts, one job a module (humanoid_recording.run_report puts them together).

- ``run_data``: a run's topics from its bag and its key times (no ROS).
- ``physics``: the figures computed from them: torque against the actuator model, tracking,
  centroidal momentum, the lift-off and touchdown momentum, contact forces.
- ``plots``: the matplotlib figures of those.
- ``render``: MuJoCo off-screen renders of the recorded states, strips and the video.
- ``page``: index.html.
- ``planner_table``: the planner's Table III from bench_planner records.
"""
