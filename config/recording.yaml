# Parameters of the recorder and the player (ROS 2 parameter file). humanoid_recording's module
# docstrings describe the format; scripts/record.sh and scripts/replay.sh use this file.
recorder_node:
  ros__parameters:
    # Log time = receive time on this node's clock. false: system time. start.sh sets
    # use_sim_time:=true for every node but the sim, so in a graph the log times are sim time
    # (messages received before the first /clock then get log time 0). The publish time is
    # the header stamp either way.
    use_sim_time: false
    output: ''                   # bag folder to create ('' = rosbag2_<date>-<time>); never overwritten
    topics: []                   # [] = every topic of the graph, also topics that appear later
    exclude_topics: []
    include_hidden_topics: true  # the action's /execute_motion/_action/{feedback,status}
    compression: zstd            # zstd | lz4 | none (per MCAP chunk)
    chunk_size: 1048576          # bytes; chunks are also closed every flush_period_s
    flush_period_s: 0.5          # the most a kill -9 can lose
    discovery_period_s: 0.5      # graph poll for new topics (2 Hz)
    queue_depth: 1000            # history depth of every subscription (2 s at 500 Hz)
    max_queue_messages: 200000   # writer backlog bound (memory); beyond it messages are dropped
    executor: events             # events (rclpy EventsExecutor) | single

player_node:
  ros__parameters:
    use_sim_time: false          # the player paces itself on wall time
    bag: ''
    rate: 1.0                    # may be changed while playing
    start_offset: 0.0            # s of the bag skipped
    topics: []                   # [] = all
    loop: false
    publish_clock: false         # true: /clock from the log times at clock_hz (bag /clock not played)
    clock_hz: 100.0
    start_delay_s: 0.5           # wall time for discovery before the first message
    wait_for_subscribers_s: 0.0  # then wait up to this long for a subscriber on every topic
    queue_depth: 1000
    exit_when_done: true
