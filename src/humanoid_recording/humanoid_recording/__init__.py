"""rosbag2-format MCAP recorder, player and reader.

ROS-free:
- ``message_definitions``: full ``ros2msg`` schema texts as rosbag2 assembles them.
- ``bag_writer``: the bag folder (``metadata.yaml`` + ``<name>_0.mcap``), flush, safety.
- ``bag_reader``: per-topic arrays from a bag (``read_bag``), recovery of killed recordings.
- ``playback``: replay timing.

ROS nodes and helpers: ``recorder_node``, ``player_node``, ``ros_types``.
"""
