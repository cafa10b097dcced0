"""The isolated DDS environment every process this project starts runs in.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` keeps Fast DDS discovery off the external network, and a
``ROS_DOMAIN_ID`` reserved for one run keeps parallel runs (test sessions, benchmark jobs) from cross-talking.
Domains are reserved with an advisory file lock, so two runs on one machine never get the same one.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

#: Domain ids handed out; 0 (the ROS default) is left to the user. Linux allows up to 101 with default ports.
DOMAIN_RANGE = range(20, 100)
_LOCK_DIR = Path(tempfile.gettempdir()) / 'vphmpc_ros_domains'


class DomainReservation:
    """A ``ROS_DOMAIN_ID`` held by this process until :meth:`release` (or process exit)."""

    def __init__(self, domain_id: int, handle) -> None:
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        """Give the domain back."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def lock_path(domain_id: int) -> Path:
    """The lock file that marks ``domain_id`` as taken while some process holds an exclusive lock on it."""
    return _LOCK_DIR / f'{domain_id}.lock'


def reserve_domain() -> DomainReservation:
    """Reserve a free domain id: the first in :data:`DOMAIN_RANGE` whose lock file no other process holds."""
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = os.getpid() % len(DOMAIN_RANGE)  # spread parallel runs so they rarely probe the same files
    for k in range(len(DOMAIN_RANGE)):
        domain = DOMAIN_RANGE[(start + k) % len(DOMAIN_RANGE)]
        handle = open(lock_path(domain), 'w')  # noqa: SIM115 - held open as the lock
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return DomainReservation(domain, handle)
    raise RuntimeError(f'no free ROS_DOMAIN_ID in {DOMAIN_RANGE}: too many parallel runs')


def isolated_env(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """A copy of ``base`` (default: this process's environment) confined to localhost and ``domain_id``."""
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.pop('ROS_STATIC_PEERS', None)
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env
