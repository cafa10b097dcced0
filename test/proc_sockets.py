"""The sockets of running processes, read from /proc (no root, no ``ss``): for the tests that DDS stays on loopback.

A process's sockets are the ``socket:[inode]`` links in ``/proc/PID/fd``; their local addresses are in the
``/proc/PID/net/{udp,udp6,tcp,tcp6}`` tables of its network namespace, keyed by inode.
"""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

PROTOCOLS = ('udp', 'udp6', 'tcp', 'tcp6')
TCP_LISTEN = '0A'  # the st column of a listening TCP socket (include/net/tcp_states.h)


@dataclass(frozen=True)
class BoundSocket:
    """A socket that can receive from ``address``:``port`` (a bound UDP socket or a listening TCP one)."""

    pid: int
    protocol: str  # udp | udp6 | tcp | tcp6
    address: str  # local address, e.g. '127.0.0.1', '0.0.0.0', '::1'
    port: int

    @property
    def loopback(self) -> bool:
        """Whether only this machine can reach it (127.0.0.0/8 or ::1); 0.0.0.0 and :: are every interface."""
        return ipaddress.ip_address(self.address).is_loopback


def decode_address(hex_address: str) -> str:
    """The text form of an address as /proc/net prints it: 32-bit words in host (little-endian) byte order.

    ``0100007F`` -> ``127.0.0.1``; 32 hex digits -> an IPv6 address.
    """
    raw = bytes.fromhex(hex_address)
    if len(raw) not in (4, 16):
        raise ValueError(f'{hex_address!r}: not an IPv4 or IPv6 address of /proc/net')
    swapped = b''.join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    return str(ipaddress.ip_address(swapped))


def parse_table(text: str, protocol: str) -> dict[int, tuple[str, int]]:
    """inode -> (local address, port) of the receiving sockets in one /proc/net table (header line skipped).

    UDP sockets with port 0 (created, not bound) and TCP sockets that do not listen are left out.
    """
    found = {}
    for line in text.splitlines()[1:]:
        fields = line.split()
        if len(fields) < 10:
            continue
        hex_address, _, hex_port = fields[1].partition(':')
        port, state, inode = int(hex_port, 16), fields[3], int(fields[9])
        if port == 0 or (protocol.startswith('tcp') and state != TCP_LISTEN):
            continue
        found[inode] = (decode_address(hex_address), port)
    return found


def socket_inodes(pid: int) -> set[int]:
    """The inodes of the sockets process ``pid`` has open (empty when it is gone)."""
    inodes = set()
    try:
        fds = list(Path(f'/proc/{pid}/fd').iterdir())
    except OSError:
        return inodes
    for fd in fds:
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith('socket:['):
            inodes.add(int(target[len('socket:[') : -1]))
    return inodes


def sockets_of(pids) -> list[BoundSocket]:
    """Every receiving socket (see :func:`parse_table`) of the processes ``pids`` that are still alive."""
    found = []
    for pid in pids:
        inodes = socket_inodes(pid)
        if not inodes:
            continue
        for protocol in PROTOCOLS:
            try:
                table = parse_table(Path(f'/proc/{pid}/net/{protocol}').read_text(), protocol)
            except OSError:
                continue
            found += [BoundSocket(pid, protocol, *table[i]) for i in inodes & table.keys()]
    return found


def descendants(root: int) -> set[int]:
    """The live processes below ``root`` (children, grandchildren, ...), from the parent ids in /proc/PID/stat."""
    parents = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        parents[int(entry.name)] = int(stat.rsplit(')', 1)[1].split()[1])  # after "(comm)": state, ppid
    found, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found
