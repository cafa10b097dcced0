"""The recorder core: exact bytes in the bag, every message counted, errors reported, the bag always closed."""

import threading

import pytest
from rosbags.rosbag2 import Reader

from vphmpc_ros.recording.bag_io import CONTRACT_BY_NAME, RELIABLE_QOS, BagError, TopicSpec
from vphmpc_ros.recording.bag_recorder import BagRecorder

SCAN, DRIVE = CONTRACT_BY_NAME['/scan'], CONTRACT_BY_NAME['/drive']


def raw_messages(bag):
    with Reader(bag) as reader:
        return [(c.topic, t, bytes(data)) for c, t, data in reader.messages()]


def payload(topic: str, k: int) -> bytes:
    """Distinct opaque bytes per message (the recorder never parses what it stores)."""
    return f'{topic}#{k}'.encode() * (1 + k % 7)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bytes_are_stored_exactly_and_counted(tmp_path, storage):
    recorder = BagRecorder(tmp_path / 'bag', storage, [SCAN, DRIVE])
    sent = []

    def producer():  # the executor thread of the node
        for k in range(300):
            for topic in ('/scan', '/drive'):
                recorder.submit(topic, 1_000 + 10 * k, payload(topic, k))
                sent.append((topic, 1_000 + 10 * k, payload(topic, k)))

    thread = threading.Thread(target=producer)
    thread.start()
    thread.join()
    report = recorder.close()
    assert report.received == {'/scan': 300, '/drive': 300} == report.written
    assert (report.dropped, report.backlog, report.error, report.level) == (0, 0, '', 'ok')
    stored = raw_messages(tmp_path / 'bag')
    for topic in ('/scan', '/drive'):
        assert [m for m in stored if m[0] == topic] == [m for m in sent if m[0] == topic]
    assert 'bag' in report.summary() and '/scan 300/300' in report.summary()


def test_messages_after_close_are_counted_as_dropped(tmp_path):
    recorder = BagRecorder(tmp_path / 'bag', 'mcap', [DRIVE])
    recorder.submit('/drive', 5, b'first')
    recorder.close()
    recorder.submit('/drive', 6, b'late')
    report = recorder.close()  # idempotent
    assert (report.received, report.written, report.dropped, report.level) == ({'/drive': 2}, {'/drive': 1}, 1, 'warn')
    assert raw_messages(tmp_path / 'bag') == [('/drive', 5, b'first')]


def test_a_write_error_is_reported_and_the_bag_still_closes(tmp_path):
    recorder = BagRecorder(tmp_path / 'bag', 'sqlite3', [DRIVE])
    recorder.submit('/drive', 1, b'good')
    recorder.submit('/drive', 2, object())  # not bytes: the storage refuses it
    recorder.submit('/drive', 3, b'after the error')
    report = recorder.close()
    assert report.level == 'error' and report.error
    assert (report.received['/drive'], report.written['/drive'], report.dropped) == (3, 1, 2)
    assert raw_messages(tmp_path / 'bag') == [('/drive', 1, b'good')]


def test_topics_can_be_added_while_recording(tmp_path):
    recorder = BagRecorder(tmp_path / 'bag', 'mcap', [DRIVE])
    extra = TopicSpec('/extra', 'std_msgs/msg/String', RELIABLE_QOS)
    recorder.add_topic(extra)
    recorder.submit('/extra', 9, b'x')
    with pytest.raises(BagError, match='recorded already'):
        recorder.add_topic(extra)
    with pytest.raises(BagError, match='unknown to the bag typestore'):
        recorder.add_topic(TopicSpec('/odd', 'no_such_msgs/msg/Thing', RELIABLE_QOS))
    report = recorder.close()
    assert report.written == {'/drive': 0, '/extra': 1}
    assert raw_messages(tmp_path / 'bag') == [('/extra', 9, b'x')]


def test_an_existing_output_folder_is_refused(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(BagError, match='exists already'):
        BagRecorder(tmp_path / 'bag', 'mcap', [DRIVE])


def test_losses_outside_the_recorder_are_reported_with_their_topic(tmp_path):
    recorder = BagRecorder(tmp_path / 'bag', 'mcap', [SCAN, DRIVE])
    recorder.count_lost('/scan', 3)
    recorder.count_lost('/scan', 2)
    recorder.count_incompatible('/drive')
    report = recorder.close()
    assert (report.lost, report.incompatible, report.level) == ({'/scan': 5}, {'/drive': 1}, 'warn')
    assert ('lost /scan', '5') in report.values() and ('incompatible /drive', '1') in report.values()
    assert 'lost in transport: /scan 5' in report.summary() and '/drive' in report.message
