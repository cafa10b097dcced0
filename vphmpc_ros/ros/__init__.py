"""ROS plumbing: message conversion, parameters, QoS events, executor, DDS environment, process helpers."""
