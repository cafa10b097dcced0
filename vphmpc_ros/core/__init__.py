"""Pure algorithms: numpy/scipy/osqp only, no rclpy, no message types, no simulator."""
