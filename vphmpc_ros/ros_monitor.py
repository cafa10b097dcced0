"""The episode runner's own rclpy node: episode state, clock, commands, scan-to-drive latency and diagnostics.

It runs in the runner's process, in its own rclpy context on the run's isolated domain (``vphmpc_ros/runner.py``).
"""

from __future__ import annotations

import contextlib
import struct
import time


class EpisodeMonitor:
    """The runner's own rclpy node (own context): episode state, clock, commands and node diagnostics."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from ackermann_msgs.msg import AckermannDriveStamped
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import LaserScan

        from vphmpc_ros.conversions import stamp_to_sec

        self._stamp_to_sec = stamp_to_sec
        self.context = Context()
        # the runner handles SIGINT itself (it must stop the nodes first), so rclpy installs no handler
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('episode_runner', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.episode: dict[str, str] = {}
        self.sim_time = 0.0
        self.drive_stamps: list[float] = []
        self.drive_steering: list[float] = []
        self.latency_samples: dict[str, list[float]] = {}             # node -> compute times [s], one per report
        self.latency_percentiles: dict[str, dict[str, float]] = {}   # node -> its own {p50, p99} [ms] since start
        # scans are only timed (raw: not deserialised); subscribing lets the simulator wait for the monitor. Created
        # before /drive: the executor takes ready messages in subscription order, and a scan taken after its own
        # /drive would lose its latency sample
        self.scan_arrivals: dict[tuple[int, int], float] = {}   # stamp -> wall time [s] the scan reached the monitor
        self.scan_to_drive: list[float] = []                    # [s] wall, scan arrival -> the /drive stamped with it
        self.node.create_subscription(LaserScan, '/scan', self._on_scan, qos_profile_sensor_data, raw=True)
        self.node.create_subscription(DiagnosticArray, '/sim/episode', self._on_episode, latched)
        self.node.create_subscription(Clock, '/clock', self._on_clock, 10)
        self.node.create_subscription(AckermannDriveStamped, '/drive', self._on_drive, 100)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)

    def _on_episode(self, msg) -> None:
        for status in msg.status:
            if status.name == 'episode':
                self.episode = {'state': status.message, **{kv.key: kv.value for kv in status.values}}

    def _on_scan(self, raw: bytes) -> None:
        # the stamp is the first field of the CDR body (after the 4-byte encapsulation header): no deserialisation
        sec, nanosec = struct.unpack_from('<iI' if raw[1] == 1 else '>iI', raw, 4)
        self.scan_arrivals[(sec, nanosec)] = time.monotonic()

    def _on_clock(self, msg) -> None:
        self.sim_time = self._stamp_to_sec(msg.clock)

    def _on_drive(self, msg) -> None:
        sent = self.scan_arrivals.pop((msg.header.stamp.sec, msg.header.stamp.nanosec), None)
        if sent is not None:
            self.scan_to_drive.append(time.monotonic() - sent)
        self.drive_stamps.append(self._stamp_to_sec(msg.header.stamp))
        self.drive_steering.append(float(msg.drive.steering_angle))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            sample = values.get('compute_time_ms')
            if sample is None:
                continue
            node = status.hardware_id or status.name.split(':')[0].strip()
            with contextlib.suppress(ValueError):
                if 'compute_time_p99_ms' in values:  # percentiles over every command (mpc_node): the newest wins
                    self.latency_percentiles[node] = {'p50': float(values['compute_time_p50_ms']),
                                                      'p99': float(values['compute_time_p99_ms']),
                                                      'n': int(values.get('commands', 0))}
                else:
                    self.latency_samples.setdefault(node, []).append(float(sample) * 1e-3)

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for about ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while True:
            remaining = end - time.monotonic()
            if remaining <= 0:
                return
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
