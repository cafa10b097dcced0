"""Recording: rosbag2 bag reading and writing."""
