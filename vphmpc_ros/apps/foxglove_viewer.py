"""A headless Foxglove WebSocket client: the viewer of the live view's tests and of ``tools/bench_stack.py
--foxglove``, which stands in for the Foxglove app (it subscribes channels and takes their messages).

Protocol (subprotocol ``foxglove.sdk.v1``): the server sends JSON text frames (``serverInfo``, then ``advertise``
with the channels: id, topic, encoding, schemaName, schema, schemaEncoding); the client answers ``subscribe`` with
its own subscription ids; the server then sends binary frames: opcode 1 (message data: subscription id uint32,
log time uint64 [ns], payload) or opcode 2 (time: uint64 [ns]), little-endian.
"""

from __future__ import annotations

import json
import re
import struct
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 1  # binary opcode: a message of a subscribed channel
TIME = 2  # binary opcode: the server's time
_MESSAGE_HEADER = struct.Struct('<BIQ')  # opcode, subscription id, log time [ns]
_TIME_FRAME = struct.Struct('<BQ')  # opcode, time [ns]
_TOPIC_PREFIX = re.compile(r'/[A-Za-z0-9_/]*')  # the characters of a ROS 2 topic name (and / between its parts)


@dataclass(frozen=True)
class ReceivedMessage:
    """One message of a channel: its topic, log time [ns] and payload (for ``cdr`` channels, the CDR bytes)."""

    topic: str
    log_time: int
    data: bytes


class FoxgloveViewer:
    """Connects to ``url``, subscribes the channels of ``topics`` (all when None) as they are advertised, and keeps
    per topic the count, the first and the newest message. Runs in its own thread: :meth:`start`, :meth:`close`.
    """

    def __init__(self, url: str, topics: Iterable[str] | None = None, connect_timeout: float = 20.0) -> None:
        self.url = url
        self.topics = None if topics is None else set(topics)
        self.connect_timeout = connect_timeout  # [s] wall: the server may come up after the viewer starts
        self.channels: dict[str, dict] = {}  # topic -> its advertised channel (id, encoding, schema, ...)
        self.counts: dict[str, int] = {}
        self.first: dict[str, ReceivedMessage] = {}
        self.newest: dict[str, ReceivedMessage] = {}
        self.server_time: int | None = None  # [ns] the newest time frame
        self.error = ''
        self._topic_of: dict[int, str] = {}  # subscription id -> topic
        self._changed = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> FoxgloveViewer:
        """Start the receiving thread; return ``self``."""
        self._thread = threading.Thread(target=self._run, name='foxglove_viewer', daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread (closing the connection)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def wait_for(self, topic: str, timeout: float) -> ReceivedMessage:
        """The first message of ``topic``, waiting up to ``timeout`` seconds of wall time; ``AssertionError`` after."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while topic not in self.first:
                left = deadline - time.monotonic()
                if left <= 0 or (self.error and self._thread is not None and not self._thread.is_alive()):
                    raise AssertionError(
                        f'no message on {topic} from {self.url} within {timeout:.0f} s '
                        f'(advertised: {sorted(self.channels)}; received: {self.counts}; error: {self.error or "none"})'
                    )
                self._changed.wait(min(left, 0.1))
            return self.first[topic]

    def _connect(self):
        from websockets.sync.client import connect  # the websockets package: tests and benchmarks only

        deadline = time.monotonic() + self.connect_timeout
        while True:
            try:
                return connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=5.0)
            except OSError:
                if time.monotonic() > deadline or self._stop.is_set():
                    raise
                time.sleep(0.1)

    def _run(self) -> None:
        try:
            with self._connect() as ws:
                while not self._stop.is_set():
                    try:
                        frame = ws.recv(timeout=0.1)
                    except TimeoutError:
                        continue
                    if isinstance(frame, str):
                        self._on_text(ws, json.loads(frame))
                    else:
                        self._on_binary(frame)
        except Exception as exc:  # closed by the server at the end of a run, or never reached
            self.error = f'{type(exc).__name__}: {exc}'
        finally:
            with self._changed:
                self._changed.notify_all()

    def _on_text(self, ws, message: dict) -> None:
        if message.get('op') != 'advertise':
            return
        subscriptions = []
        for channel in message.get('channels', []):
            topic = channel['topic']
            self.channels[topic] = channel
            if self.topics is None or topic in self.topics:
                subscription_id = len(self._topic_of) + 1
                self._topic_of[subscription_id] = topic
                subscriptions.append({'id': subscription_id, 'channelId': channel['id']})
        if subscriptions:
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))

    def _on_binary(self, frame: bytes) -> None:
        if frame[0] == TIME and len(frame) >= _TIME_FRAME.size:
            self.server_time = _TIME_FRAME.unpack_from(frame)[1]
            return
        if frame[0] != MESSAGE_DATA or len(frame) < _MESSAGE_HEADER.size:
            return
        _, subscription_id, log_time = _MESSAGE_HEADER.unpack_from(frame)
        topic = self._topic_of.get(subscription_id)
        if topic is None:
            return
        received = ReceivedMessage(topic, log_time, bytes(frame[_MESSAGE_HEADER.size :]))
        with self._changed:
            self.counts[topic] = self.counts.get(topic, 0) + 1
            self.first.setdefault(topic, received)
            self.newest[topic] = received
            self._changed.notify_all()


def layout_topics(layout: dict) -> set[str]:
    """Every topic a Foxglove layout names: each key or string value that starts with ``/`` (a topic, or a message
    path such as ``/drive.drive.speed`` or ``/sim/episode.status[0]``), cut at the first character that a ROS topic
    name cannot hold.
    """
    found: set[str] = set()

    def visit(value) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                visit(key)
                visit(item)
        elif isinstance(value, list):
            for item in value:
                visit(item)
        elif isinstance(value, str) and value.startswith('/'):
            match = _TOPIC_PREFIX.match(value)
            if match:
                found.add(match.group(0).rstrip('/'))

    visit(layout)
    return found
