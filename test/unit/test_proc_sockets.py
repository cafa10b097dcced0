"""The /proc socket reader of the loopback tests: hand-written table lines, and sockets this process binds."""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from proc_sockets import BoundSocket, decode_address, descendants, parse_table, sockets_of

HEADER = '  sl  local_address rem_address   st tx_queue rx_queue tr tm->when retrnsmt   uid  timeout inode\n'


def line(local: str, state: str, inode: int) -> str:
    return f'  1: {local} 00000000:0000 {state} 00000000:00000000 00:00000000 00000000  1000  0 {inode} 2 0 0\n'


@pytest.mark.parametrize(
    ('hex_address', 'text'),
    [
        ('0100007F', '127.0.0.1'),  # 7F 00 00 01 as one little-endian word
        ('020200C0', '192.0.2.2'),
        ('00000000', '0.0.0.0'),
        ('00000000000000000000000001000000', '::1'),
        ('00000000000000000000000000000000', '::'),
    ],
)
def test_decode_address(hex_address, text):
    assert decode_address(hex_address) == text


def test_decode_address_rejects_other_lengths():
    with pytest.raises(ValueError, match='not an IPv4 or IPv6 address'):
        decode_address('0100')


def test_parse_table_keeps_bound_udp_and_listening_tcp():
    udp = HEADER + line('0100007F:1CE8', '07', 11) + line('00000000:0000', '07', 12) + line('020200C0:0050', '07', 13)
    assert parse_table(udp, 'udp') == {11: ('127.0.0.1', 7400), 13: ('192.0.2.2', 80)}  # port 0: not bound
    tcp = HEADER + line('00000000:1F90', '0A', 21) + line('0100007F:A000', '01', 22)  # listening, established
    assert parse_table(tcp, 'tcp') == {21: ('0.0.0.0', 8080)}


def test_loopback():
    assert BoundSocket(1, 'udp', '127.0.0.1', 1).loopback and BoundSocket(1, 'udp6', '::1', 1).loopback
    assert not BoundSocket(1, 'udp', '0.0.0.0', 1).loopback
    assert not BoundSocket(1, 'udp', '192.0.2.2', 1).loopback
    assert not BoundSocket(1, 'udp6', '::', 1).loopback


def test_sockets_of_this_process_are_found_with_their_addresses():
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as local,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as anywhere,
    ):
        local.bind(('127.0.0.1', 0))
        anywhere.bind(('0.0.0.0', 0))
        found = {(s.address, s.port) for s in sockets_of([os.getpid()]) if s.protocol == 'udp'}
        assert ('127.0.0.1', local.getsockname()[1]) in found
        assert ('0.0.0.0', anywhere.getsockname()[1]) in found


def test_descendants_finds_grandchildren():
    child = subprocess.Popen(
        [sys.executable, '-c', 'import subprocess, sys; subprocess.run([sys.executable, "-c", "input()"])'],
        stdin=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 10.0
        while len(descendants(child.pid)) < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        below = descendants(child.pid)
        assert len(below) == 1 and child.pid not in below
        assert child.pid in descendants(os.getpid())
    finally:
        for pid in descendants(child.pid):
            os.kill(pid, signal.SIGKILL)
        child.kill()
        child.wait()
        child.stdin.close()
