"""rosbag2-format MCAP recorder, player and reader."""
