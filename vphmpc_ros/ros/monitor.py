"""The episode runner's own rclpy node: episode state, clock and diagnostics.

It runs in the runner's process, in its own rclpy context on the run's isolated domain (``vphmpc_ros/apps/runner.py``),
and makes the runner's service calls to the stack (a new episode through sim_node's parameters, a reset): the
runner itself touches no rclpy.
It polls: it sleeps, then takes what came meanwhile, rather than waking at every message. The runner shares the
machine's cores with the nodes, and each wake-up of an rclpy executor costs CPU: woken by the clock, the scans and
the commands, the monitor took a sizeable share of each lock-step cycle (the A/B with ``tools/bench_stack.py`` is in
the README, "Speed of the whole stack"). The commands and the scan-to-drive latency come from the simulator's result
instead, which receives every command.
"""

from __future__ import annotations

import contextlib
import time


class EpisodeMonitor:
    """The runner's own rclpy node (own context): episode state, sim time and node diagnostics."""

    def __init__(self, domain_id: int) -> None:
        # rclpy and the messages load here, not at import: the runner's module (options, --help, the bench's
        # planning) stays free of rclpy
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock

        from vphmpc_ros.ros.conversions import stamp_to_sec
        from vphmpc_ros.ros.events import subscribe

        self._stamp_to_sec = stamp_to_sec
        self.context = Context()
        # the runner handles SIGINT itself (it must stop the nodes first), so rclpy installs no handler
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('episode_runner', context=self.context)
        # rclpy's wait-set executor, not the nodes' (ros/executor.py): a poll spins until a spin_once(0) takes no
        # message, and the EventsExecutor's spin_once(0) runs one queued event, which may be no message: polls
        # end early. With it here the runner stopped the stack 0.20-0.49 s after the episode's end (6 of 6
        # vphmpc-run of a BARN world, 80a8157), with this executor 0.02-0.04 s (10 of 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.episode: dict[str, str] = {}
        self.sim_time = 0.0
        self.latency_samples: dict[str, list[float]] = {}  # node -> compute times [s], one per report
        self.latency_percentiles: dict[str, dict[str, float]] = {}  # node -> its own {p50, p99} [ms] since start
        # node -> (episode id, episode state) its newest percentiles were reported in ('' where it did not say)
        self.latency_episode: dict[str, tuple[str, str]] = {}
        self._taken = 0  # messages taken, so that a poll knows when it has taken all
        self._clients: dict[str, object] = {}  # service name -> client (a long-lived stack's episodes reuse them)
        for msg_type, topic, callback, qos in (
            (DiagnosticArray, '/sim/episode', self._on_episode, latched),
            (Clock, '/clock', self._on_clock, 1),  # only the newest time counts
            (DiagnosticArray, '/diagnostics', self._on_diagnostics, 100),
        ):  # a report a second a node: many polls
            subscribe(self.node, msg_type, topic, callback, qos)

    def _on_episode(self, msg) -> None:
        self._taken += 1
        for status in msg.status:
            if status.name == 'episode':
                self.episode = {'state': status.message, **{kv.key: kv.value for kv in status.values}}

    def _on_clock(self, msg) -> None:
        self._taken += 1
        self.sim_time = self._stamp_to_sec(msg.clock)

    def _on_diagnostics(self, msg) -> None:
        self._taken += 1
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            sample = values.get('compute_time_ms')
            if sample is None:
                continue
            node = status.hardware_id or status.name.split(':')[0].strip()
            with contextlib.suppress(ValueError):
                if 'compute_time_p99_ms' in values:  # percentiles over the episode (vph_node, mpc_node): newest wins
                    self.latency_percentiles[node] = {
                        'p50': float(values['compute_time_p50_ms']),
                        'p99': float(values['compute_time_p99_ms']),
                        'n': int(values.get('compute_samples', 0)),
                    }
                    self.latency_episode[node] = (values.get('episode', ''), values.get('episode_state', ''))
                else:
                    self.latency_samples.setdefault(node, []).append(float(sample) * 1e-3)

    def client(self, srv_type, name: str):
        """A client of the service ``name`` (made once; :meth:`spin_for` takes its answers)."""
        if name not in self._clients:
            self._clients[name] = self.node.create_client(srv_type, name)
        return self._clients[name]

    def call(self, srv_type, name: str, request, timeout: float, alive):
        """Call the service ``name`` with ``request`` and return its answer; :class:`TimeoutError` naming what is
        missing when the service is not there or does not answer within ``timeout`` [s] wall, or once ``alive()``
        is false (the stack died).
        """
        client = self.client(srv_type, name)
        deadline = time.monotonic() + timeout
        while not client.service_is_ready():
            if time.monotonic() > deadline or not alive():
                raise TimeoutError(f'{name}: the service is not available')
            self.spin_for(0.005)
        future = client.call_async(request)
        while not future.done():
            if time.monotonic() > deadline or not alive():
                raise TimeoutError(f'{name}: no answer within {timeout:.0f} s')
            self.spin_for(0.002)
        return future.result()

    def set_parameters(self, node: str, values: dict, timeout: float, alive):
        """Set ``values`` (name -> value) on ``node`` at once (``set_parameters_atomically``); the
        ``SetParametersResult`` (see :meth:`call` for the timeout).
        """
        from rcl_interfaces.srv import SetParametersAtomically
        from rclpy.parameter import Parameter

        request = SetParametersAtomically.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]
        )
        return self.call(SetParametersAtomically, f'/{node}/set_parameters_atomically', request, timeout, alive).result

    def trigger(self, name: str, timeout: float, alive):
        """Call the ``std_srvs/Trigger`` service ``name``; its answer (see :meth:`call` for the timeout)."""
        from std_srvs.srv import Trigger

        return self.call(Trigger, name, Trigger.Request(), timeout, alive)

    def spin_for(self, seconds: float) -> None:
        """Sleep ``seconds`` of wall time, then take every message that came meanwhile (see the module docstring)."""
        time.sleep(seconds)
        # each spin_once(0) takes at most one message of each ready subscription: go on until one takes none
        while True:
            taken = self._taken
            self.executor.spin_once(timeout_sec=0.0)
            if self._taken == taken:
                return

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        import rclpy  # loaded by __init__ already (see there)

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
