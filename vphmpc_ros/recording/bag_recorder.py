"""The recorder's core: serialised messages -> a rosbag2 bag, written on a thread of its own, every message counted.

Pure (rosbags, threading; no rclpy): the node's subscription callbacks only hand ``(topic, timestamp, bytes)`` to
:meth:`BagRecorder.submit`, which queues them (a few microseconds), so a slow disk never stalls the executor. One
writer thread owns the rosbags writer; :meth:`BagRecorder.close` drains the queue, closes the bag (metadata.yaml
and the storage's index) and returns the final counts. Nothing is dropped silently: a message is either written or
counted in ``dropped`` (submitted after closing, or after a write error).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from vphmpc_ros.recording.bag_io import BagError, TopicSpec, add_topic, check_recordable, open_writer

#: A backlog of more queued messages than this makes the recorder's diagnostics WARN.
BACKLOG_WARN = 1000  # [messages]
_STOP = object()


@dataclass(frozen=True)
class RecorderReport:
    """Counts of a recorder at one moment, per topic and in total."""

    output: str
    storage: str
    received: dict[str, int]
    written: dict[str, int]
    dropped: int
    backlog: int  # [messages] queued, not yet written
    error: str = ''
    closed: bool = False
    incompatible: dict[str, int] = field(default_factory=dict)  # topic -> publishers refused for their QoS
    lost: dict[str, int] = field(default_factory=dict)  # topic -> samples DDS reports lost on the way to us

    @property
    def total_received(self) -> int:
        """Messages submitted so far, over all topics."""
        return sum(self.received.values())

    @property
    def total_written(self) -> int:
        """Messages written to the bag so far, over all topics."""
        return sum(self.written.values())

    @property
    def level(self) -> str:
        """``'error'`` after a write error, ``'warn'`` with a large backlog or dropped messages, else ``'ok'``."""
        if self.error:
            return 'error'
        return 'warn' if self.dropped or self.incompatible or self.lost or self.backlog > BACKLOG_WARN else 'ok'

    @property
    def message(self) -> str:
        """One line for a DiagnosticStatus message."""
        if self.error:
            return f'write error: {self.error}'
        state = 'closed' if self.closed else 'recording'
        text = f'{state}: {self.total_written}/{self.total_received} messages written, {self.dropped} dropped'
        if self.incompatible:
            text += f'; QoS-incompatible publishers on {", ".join(self.incompatible)}'
        if self.lost:
            text += f'; {sum(self.lost.values())} lost in transport'
        return text

    def values(self) -> list[tuple[str, str]]:
        """Key/value pairs for diagnostics: totals, then per topic."""
        pairs = [
            ('received', str(self.total_received)),
            ('written', str(self.total_written)),
            ('dropped', str(self.dropped)),
            ('backlog', str(self.backlog)),
            ('output', self.output),
            ('storage', self.storage),
        ]
        for topic in self.received:
            pairs += [
                (f'received {topic}', str(self.received[topic])),
                (f'written {topic}', str(self.written.get(topic, 0))),
            ]
        pairs += [(f'incompatible {topic}', str(n)) for topic, n in self.incompatible.items()]
        pairs += [(f'lost {topic}', str(n)) for topic, n in self.lost.items()]
        return pairs

    def summary(self) -> str:
        """The log line at exit: totals and ``topic written/received`` per topic."""
        per_topic = ', '.join(f'{t} {self.written.get(t, 0)}/{n}' for t, n in self.received.items())
        text = (
            f'bag {self.output} ({self.storage}): {self.total_written} of {self.total_received} received '
            f'messages written, {self.dropped} dropped; per topic written/received: {per_topic}'
        )
        if self.incompatible:
            text += f'; not recorded: QoS-incompatible publishers on {", ".join(self.incompatible)}'
        if self.lost:
            text += '; lost in transport: ' + ', '.join(f'{t} {n}' for t, n in self.lost.items())
        return f'{text}; ERROR: {self.error}' if self.error else text


class BagRecorder:
    """Write serialised (CDR) messages of the given topics to a new rosbag2 bag from a writer thread.

    The writer thread opens, writes and closes the bag (sqlite3 connections must stay on the thread that made
    them); the constructor returns once the bag is open, or raises its ``BagError``.
    """

    def __init__(self, output: Path | str, storage: str, topics: Sequence[TopicSpec]) -> None:
        self.output = Path(output)
        self.storage = storage
        for spec in topics:
            check_recordable(spec)
        self._received: dict[str, int] = {spec.name: 0 for spec in topics}
        self._written: dict[str, int] = {spec.name: 0 for spec in topics}
        self._dropped_late = 0  # submitted after close (executor thread)
        self._dropped_failed = 0  # not written because of a write error (writer thread)
        self._error = ''
        self._closed = False
        self._incompatible: dict[str, int] = {}
        self._lost: dict[str, int] = {}
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()  # orders submit() against close(), so that no message slips past the stop
        opened = threading.Event()
        self._open_error: Exception | None = None
        self._thread = threading.Thread(target=self._run, args=(list(topics), opened), name='bag-writer', daemon=True)
        self._thread.start()
        opened.wait()
        if self._open_error is not None:
            self._thread.join()
            raise self._open_error

    @property
    def topics(self) -> list[str]:
        """Topics declared in the bag, in order."""
        return list(self._received)

    def add_topic(self, spec: TopicSpec) -> None:
        """Declare one more topic (e.g. found by discovery); messages submitted afterwards are written to it."""
        with self._lock:
            if self._closed:
                raise BagError(f'bag {self.output} is closed')
            if spec.name in self._received:
                raise BagError(f'topic {spec.name} is recorded already')
            check_recordable(spec)
            self._received[spec.name] = 0
            self._written[spec.name] = 0
            self._queue.put(spec)

    def submit(self, topic: str, timestamp: int, data: bytes) -> None:
        """Queue one serialised message of a declared topic, received at ``timestamp`` [ns]."""
        with self._lock:
            self._received[topic] += 1
            if self._closed:
                self._dropped_late += 1
                return
            self._queue.put((topic, timestamp, data))

    def count_incompatible(self, topic: str) -> None:
        """Note a publisher of ``topic`` whose QoS the subscription cannot match: its messages are lost."""
        self._incompatible[topic] = self._incompatible.get(topic, 0) + 1

    def count_lost(self, topic: str, count: int) -> None:
        """Note ``count`` messages of ``topic`` that the middleware reports lost before they reached us."""
        self._lost[topic] = self._lost.get(topic, 0) + count

    def report(self) -> RecorderReport:
        """The counts now."""
        return RecorderReport(
            output=str(self.output),
            storage=self.storage,
            received=dict(self._received),
            written=dict(self._written),
            dropped=self._dropped_late + self._dropped_failed,
            backlog=self._queue.qsize(),
            error=self._error,
            closed=self._closed,
            incompatible=dict(self._incompatible),
            lost=dict(self._lost),
        )

    def close(self) -> RecorderReport:
        """Write what is queued, close the bag and return the final counts. Idempotent."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self._queue.put(_STOP)
        self._thread.join()
        return self.report()

    def _run(self, topics: list[TopicSpec], opened: threading.Event) -> None:
        """Writer thread: open the bag, write queued items in order until the stop marker, close the bag."""
        try:
            writer = open_writer(self.output, self.storage)
            writer.set_custom_data('recorded_by', 'vphmpc_ros recorder_node')
            connections = {spec.name: add_topic(writer, spec.name, spec.msgtype, spec.qos) for spec in topics}
        except Exception as exc:
            self._open_error = exc if isinstance(exc, BagError) else BagError(f'{self.output}: {exc}')
            return
        finally:
            opened.set()
        while (item := self._queue.get()) is not _STOP:
            try:
                if isinstance(item, TopicSpec):
                    connections[item.name] = add_topic(writer, item.name, item.msgtype, item.qos)
                    continue
                topic, timestamp, data = item
                if self._error:
                    self._dropped_failed += 1
                    continue
                writer.write(connections[topic], timestamp, data)
                self._written[topic] += 1
            except Exception as exc:  # e.g. disk full: counted and reported, never silent
                self._error = self._error or f'{type(exc).__name__}: {exc}'
                if not isinstance(item, TopicSpec):
                    self._dropped_failed += 1
        try:
            writer.close()
        except Exception as exc:  # reported in the counts: the node must still exit cleanly
            self._error = self._error or f'closing the bag failed: {type(exc).__name__}: {exc}'
