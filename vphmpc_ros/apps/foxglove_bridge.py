"""The live view of ``vphmpc-run --foxglove [PORT]``: the running stack served over the Foxglove WebSocket protocol.

A Foxglove WebSocket server (``foxglove-sdk``, bound to 127.0.0.1 only) advertises one channel per topic of the
README's topic table, each with its ROS 2 schema (schema encoding ``ros2msg``: the ``.msg`` text with the
definitions it depends on appended, as rosbag2 writes it into MCAP; taken from the bag typestore,
:func:`vphmpc_ros.recording.bag_io.typestore`) and message encoding ``cdr``. One rclpy node, in its own context on
the run's DDS domain and in a thread of the runner's process, forwards the messages (the node and its polled readers
are :class:`vphmpc_ros.ros.polled_reader.PolledReader`; this module touches no rclpy):

- **Raw bytes**: its subscriptions take the serialised CDR (``raw=True``, as recorder_node does) and hand them to
  the server unchanged: nothing is deserialised.
- **Only what is watched**, but for the simulator's gate: a topic is subscribed while a client subscribes its
  channel. vph_node and mpc_node build the histogram, the markers and the predicted path only while someone
  subscribes them, so a server that nobody watches costs the stack little more than the DDS discovery of one more
  participant. The exception is :data:`GATE_TOPICS`.
- **Counted by the simulator**: in lock-step the simulator waits for the readers of ``/scan`` and ``/goal_pose``
  (``runner.scan_subscribers``, ``runner.goal_subscribers``) before its first scan. The bridge reads both from
  its start, watched or not, and the runner counts it among them. So an episode starts only once the live view
  has matched, and a client connected before it sees its first scan. Before this, the bridge subscribed nothing
  until it had seen a clock (its reader, counted in place of mpc_node's, had let the simulator start early). An
  empty-scenario episode (18.8 s of sim time, well under a second of wall time) then often ended before the
  bridge had even discovered the simulator, about 3.5 s after the bridge's start: the client saw nothing.
- **Polling**: every :data:`POLL_PERIOD` of wall time the thread takes the newest message of each subscribed topic
  (readers keep one, see :func:`reader_depth`) straight from its reader, with no executor and no wait set
  (``PolledReader.take_newest``), and forwards it: the view refreshes at 20 Hz whatever the real-time factor, and the
  thread wakes 20 times a second rather than at every message of a lock-step run.
- **Time**: messages are stamped with the sim time of ``/clock``, which is also sent as the server's time (the
  protocol's ``time`` capability), so that the app's clock and the messages' header stamps agree.

The server speaks subprotocol ``foxglove.sdk.v1`` (that of foxglove_bridge 3.x), which current Foxglove apps offer.
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for the annotations only: foxglove (and rclpy) load when a bridge is made (see FoxgloveBridge)
    from foxglove import Channel

    from vphmpc_ros.recording.bag_io import TopicSpec

HOST = '127.0.0.1'  # loopback only: the live view is for this machine (README "Watching a run")
DEFAULT_PORT = 8765  # the Foxglove app's default WebSocket port
POLL_PERIOD = 0.05  # [s] wall time between two takes of the newest messages (the view's refresh period)
SERVER_NAME = 'vphmpc_ros'
#: Readers keep the newest message per poll, except where several publishers share a topic (every node reports on
#: /diagnostics once a second): there, one report per node and poll.
READER_DEPTHS = {'/diagnostics': 10}  # [messages]
#: Read from the bridge's start, watched or not: the simulator counts the live view among their readers (module
#: docstring).
GATE_TOPICS = ('/scan', '/goal_pose')


class LiveViewError(RuntimeError):
    """The live view cannot be served (the port is taken, cannot be bound, or is out of range)."""


def port_argument(text: str) -> int:
    """``--foxglove PORT`` -> the port number; ``argparse.ArgumentTypeError`` unless an integer in 0..65535
    (0: a free port chosen by the system).
    """
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a port number (an integer in 0..65535)') from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f'{port} is not a port number (0..65535; 0 picks a free port)')
    return port


def ros2msg_schema(msgtype: str) -> str:
    """The ``ros2msg`` schema of ``msgtype`` (``pkg/msg/Name``): its definition, then each definition it depends on
    after a line of 80 ``=`` and ``MSG: pkg/Name`` (the concatenation rosbag2 and MCAP use).
    """
    from vphmpc_ros.recording.bag_io import typestore  # rosbags loads only for a live view

    definition, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return definition


def reader_depth(topic: str) -> int:
    """History depth [messages] of the bridge's reader of ``topic`` (see :data:`READER_DEPTHS`)."""
    return READER_DEPTHS.get(topic, 1)


@dataclass
class _Bridged:
    """One bridged topic: its contract entry, its Foxglove channel and, while watched (always, for a topic of
    :data:`GATE_TOPICS`), its ROS subscription.
    """

    spec: TopicSpec
    channel: Channel
    subscription: object | None = None  # a PolledReader subscription

    @property
    def gate(self) -> bool:
        """Read from the bridge's start, watched or not (:data:`GATE_TOPICS`)."""
        return self.spec.name in GATE_TOPICS


class FoxgloveBridge:
    """A Foxglove WebSocket server on 127.0.0.1:``port`` fed by an rclpy node on ``domain_id`` (module docstring),
    bridging ``topics`` (default: the whole contract, ``bag_io.CONTRACT_TOPICS``).

    The server is bound before anything else: a port that is taken raises :class:`LiveViewError` naming it, before
    a node of the run has started. :meth:`start` runs the polling thread; :meth:`close` stops everything.
    """

    def __init__(
        self,
        domain_id: int,
        port: int = DEFAULT_PORT,
        topics: tuple[TopicSpec, ...] | None = None,
        poll_period: float = POLL_PERIOD,
    ) -> None:
        # foxglove and rosbags load here, not at import: the runner's module stays light without --foxglove
        import foxglove
        from foxglove.websocket import Capability

        from vphmpc_ros.recording.bag_io import CONTRACT_TOPICS

        self.poll_period = poll_period  # [s] wall
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._sim_time_ns = 0  # [ns] of the newest /clock
        self._time_sent_ns = -1  # [ns] the server time last broadcast
        self.forwarded = 0  # messages handed to the server
        self.error = ''  # why the polling thread stopped early, if it did
        self._fox_context = foxglove.Context()
        # the channels exist before the server: a client that connects at once sees them all advertised together
        self._bridged = [
            _Bridged(
                spec,
                foxglove.Channel(
                    spec.name,
                    schema=foxglove.Schema(
                        name=spec.msgtype, encoding='ros2msg', data=ros2msg_schema(spec.msgtype).encode()
                    ),
                    message_encoding='cdr',
                    context=self._fox_context,
                ),
            )
            for spec in (CONTRACT_TOPICS if topics is None else topics)
        ]
        try:
            self.server = foxglove.start_server(
                name=SERVER_NAME,
                host=HOST,
                port=port,
                capabilities=[Capability.Time],
                context=self._fox_context,
            )
        except (RuntimeError, OverflowError, ValueError) as exc:
            reason = str(exc).removeprefix('FoxgloveError: ')
            raise LiveViewError(f'--foxglove {port}: cannot serve the live view on {HOST}:{port}: {reason}') from exc
        try:
            self._init_ros(domain_id)
        except BaseException:
            self.server.stop()
            raise

    def _init_ros(self, domain_id: int) -> None:
        from vphmpc_ros.ros.polled_reader import PolledReader

        self.reader = PolledReader('foxglove_bridge', domain_id)
        try:
            self._clock = self.reader.subscribe('rosgraph_msgs/msg/Clock', '/clock', 1, True, False, raw=False)
            for bridged in self._bridged:
                if bridged.gate:
                    bridged.subscription = self._subscribe(bridged)
        except BaseException:
            self.reader.close()
            raise

    @property
    def port(self) -> int:
        """The port the server listens on (the one chosen by the system for port 0)."""
        return self.server.port

    @property
    def url(self) -> str:
        """The WebSocket address to open in Foxglove."""
        return f'ws://{HOST}:{self.port}'

    def start(self) -> FoxgloveBridge:
        """Start the polling thread (a daemon: it never keeps the runner alive); return ``self``."""
        self._thread = threading.Thread(target=self._run, name='foxglove_bridge', daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self.poll_period):
            try:
                self.poll()
            except Exception as exc:  # the episode goes on without its live view
                self.error = f'{type(exc).__name__}: {exc}'
                print(f'vphmpc-run: the Foxglove live view stopped: {self.error}', file=sys.stderr)
                return

    def poll(self) -> None:
        """Take the messages of the subscribed topics, then the sim time; subscribe the topics clients watch (and
        unsubscribe the others but :data:`GATE_TOPICS`); forward the messages, logged at the sim time (0 before the
        first clock), then send the sim time. Called by the polling thread; call it directly only when the thread is
        not running.

        The clock is taken after the messages: the simulator publishes the clock of each step before its other
        messages, so a message taken has its clock published already, and is logged no earlier than its stamp
        (taken first, the clock could miss a step whose scan then came in the same poll).
        """
        taken = []
        for bridged in self._bridged:
            if bridged.subscription is None:
                continue
            while (data := self.reader.take_newest(bridged.subscription)) is not None:
                taken.append((bridged, data))
        clock = self.reader.take_newest(self._clock)
        if clock is not None:
            self._sim_time_ns = clock.clock.sec * 1_000_000_000 + clock.clock.nanosec
        self._follow_clients()
        for bridged, data in taken:
            bridged.channel.log(data, log_time=self._sim_time_ns)
            self.forwarded += 1
        if self._sim_time_ns != self._time_sent_ns:
            self.server.broadcast_time(self._sim_time_ns)
            self._time_sent_ns = self._sim_time_ns

    def _follow_clients(self) -> None:
        """A ROS subscription for each channel that a client subscribes, none for the others (but the gate's)."""
        for bridged in self._bridged:
            if bridged.gate:
                continue
            watched = bridged.channel.has_sinks()
            if watched and bridged.subscription is None:
                bridged.subscription = self._subscribe(bridged)
            elif not watched and bridged.subscription is not None:
                self.reader.unsubscribe(bridged.subscription)
                bridged.subscription = None

    def _subscribe(self, bridged: _Bridged):
        """A raw (CDR) subscription to ``bridged``'s topic with a QoS that matches its publishers' (README table)."""
        spec = bridged.spec
        depth = reader_depth(spec.name)
        return self.reader.subscribe(spec.msgtype, spec.name, depth, spec.qos.reliable, spec.qos.transient_local, True)

    def subscribed_topics(self) -> list[str]:
        """The topics the bridge subscribes now (the gate's and those some client watches), in contract order."""
        return [b.spec.name for b in self._bridged if b.subscription is not None]

    def close(self) -> None:
        """Stop the thread and the server, destroy the node and shut its context down. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.server.stop()
        self.reader.close()
