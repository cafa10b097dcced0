# recorder_node: the stack's topics to a rosbag2 bag. Every parameter: `ros2 param describe /recorder_node <name>`.
# All are read-only (fixed at start). use_sim_time is the launcher's business (sim.launch.py, vphmpc-run):
# with it, each message is stamped in the bag with its receive time on the sim clock.
recorder_node:
  ros__parameters:
    output: ''               # bag folder to create, must not exist; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the cwd
    storage: mcap            # mcap | sqlite3
    diagnostic_period: 1.0   # [s] wall time between /diagnostics reports (received/written counts per topic)
    topics:                  # the README's topic table; any other topic is subscribed once it has publishers
      - /scan
      - /odom
      - /goal_pose
      - /vph/status
      - /vph/desired_heading
      - /vph/histogram
      - /vph/markers
      - /drive
      - /mpc/predicted_path
      - /tf
      - /tf_static
      - /clock
      - /diagnostics
      - /sim/episode
