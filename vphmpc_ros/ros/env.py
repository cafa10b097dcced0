"""The isolated DDS environment every process this project starts runs in (README: "Environment variables: DDS stays
on this machine").

Transports: Fast DDS gets the profile ``config/dds/loopback_only.xml``, which binds every UDP socket to 127.0.0.1
and carries data through shared memory, with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` so that the profile
alone decides (with ``LOCALHOST``, rmw_fastrtps_cpp appends a UDP transport of its own that binds 0.0.0.0 and the
external interfaces). Opt out with ``VPHMPC_DDS_LOCALHOST_ONLY=0`` (a multi-machine robot), or set your own
``FASTRTPS_DEFAULT_PROFILES_FILE``/``FASTDDS_DEFAULT_PROFILES_FILE``; without the profile, discovery stays
``LOCALHOST`` unless you chose another range with the opt-out.

Domains: a ``ROS_DOMAIN_ID`` reserved for one run keeps parallel runs (test sessions, benchmark jobs) from
cross-talking. Domains are reserved with an advisory file lock, so two runs on one machine never get the same one.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Mapping, MutableMapping
from pathlib import Path

from vphmpc_ros.core.paths import config_dir

#: Domain ids handed out; 0 (the ROS default) is left to the user. Linux allows up to 101 with default ports.
DOMAIN_RANGE = range(20, 100)
#: The largest ROS_DOMAIN_ID Fast DDS can open: its discovery port 7400 + 250 * id + offsets stays below 65536.
MAX_DOMAIN_ID = 232
_LOCK_DIR = Path(tempfile.gettempdir()) / 'vphmpc_ros_domains'

#: ``0`` turns the loopback-only profile off; ``1`` (or unset) keeps it.
OPT_OUT_VARIABLE = 'VPHMPC_DDS_LOCALHOST_ONLY'
#: Where Fast DDS looks for its XML profile: 2.x (Jazzy) reads the first, 3.x the second.
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


class DomainReservation:
    """A ``ROS_DOMAIN_ID`` held by this process until :meth:`release` (or process exit).

    ``from_environment``: the user chose it with ``ROS_DOMAIN_ID`` (held only when no other run held it).
    """

    def __init__(self, domain_id: int, handle, from_environment: bool = False) -> None:
        self.domain_id = domain_id
        self.from_environment = from_environment
        self._handle = handle

    def release(self) -> None:
        """Give the domain back."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def describe(self) -> str:
        """``ROS_DOMAIN_ID=N (where it came from)``, the line the runner and the demo print at start."""
        if self.from_environment:
            return f'ROS_DOMAIN_ID={self.domain_id} (from the environment)'
        return f'ROS_DOMAIN_ID={self.domain_id} (reserved for this run; set ROS_DOMAIN_ID to choose one)'


def lock_path(domain_id: int) -> Path:
    """The lock file that marks ``domain_id`` as taken while some process holds an exclusive lock on it."""
    return _LOCK_DIR / f'{domain_id}.lock'


def _try_lock(domain_id: int):
    """An open handle holding the exclusive lock of ``domain_id``, or None when another process holds it."""
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    handle = open(lock_path(domain_id), 'w')  # noqa: SIM115 - held open as the lock
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return handle


def reserve_domain() -> DomainReservation:
    """Reserve a free domain id: the first in :data:`DOMAIN_RANGE` whose lock file no other process holds."""
    start = os.getpid() % len(DOMAIN_RANGE)  # spread parallel runs so they rarely probe the same files
    for k in range(len(DOMAIN_RANGE)):
        domain = DOMAIN_RANGE[(start + k) % len(DOMAIN_RANGE)]
        handle = _try_lock(domain)
        if handle is not None:
            return DomainReservation(domain, handle)
    raise RuntimeError(f'no free ROS_DOMAIN_ID in {DOMAIN_RANGE}: too many parallel runs')


def domain_from_environment(environ: Mapping[str, str] | None = None) -> int | None:
    """The ``ROS_DOMAIN_ID`` of ``environ`` (default: this process's environment); None when unset or empty.

    Raises ``ValueError`` naming the value when it is not an integer in 0 ... :data:`MAX_DOMAIN_ID`.
    """
    value = (os.environ if environ is None else environ).get('ROS_DOMAIN_ID', '').strip()
    if not value:
        return None
    if not (value.isascii() and value.isdigit()) or int(value) > MAX_DOMAIN_ID:
        raise ValueError(f'ROS_DOMAIN_ID={value!r}: expected an integer from 0 to {MAX_DOMAIN_ID}')
    return int(value)


def domain_for_run(environ: Mapping[str, str] | None = None) -> DomainReservation:
    """The user's ``ROS_DOMAIN_ID`` when set, else a reserved free one (:func:`reserve_domain`).

    A domain of the user's is also locked when no other run holds it, so that parallel runs are not handed it
    meanwhile; when another run holds it (the test session that started this run, say) it is used all the same:
    the user chose it.
    """
    domain = domain_from_environment(environ)
    if domain is None:
        return reserve_domain()
    return DomainReservation(domain, _try_lock(domain), from_environment=True)


def loopback_profile() -> Path:
    """The Fast DDS profile that keeps every socket on the loopback interface (``config/dds``)."""
    return config_dir() / 'dds' / 'loopback_only.xml'


def _is_loopback_profile(path: str) -> bool:
    """Whether ``path`` is (a copy of) :func:`loopback_profile`: then it was set by this module or the Makefile."""
    try:
        return Path(path).read_bytes() == loopback_profile().read_bytes()
    except OSError:
        return False


def _uses_fast_dds(environ: Mapping[str, str]) -> bool:
    """Whether the RMW is Fast DDS (Jazzy's default, also when ``RMW_IMPLEMENTATION`` is unset)."""
    return environ.get('RMW_IMPLEMENTATION', '').strip() in ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')


def localhost_only_requested(environ: Mapping[str, str]) -> bool:
    """``VPHMPC_DDS_LOCALHOST_ONLY``: True when unset, empty or ``1``, False for ``0``; ``ValueError`` otherwise."""
    value = environ.get(OPT_OUT_VARIABLE, '').strip()
    if value not in ('', '0', '1'):
        raise ValueError(f'{OPT_OUT_VARIABLE}={value!r}: expected 0 (DDS on the network) or 1 (loopback only)')
    return value != '0'


def dds_env(base: Mapping[str, str] | None = None, *, loopback_only: bool | None = None) -> dict[str, str]:
    """A copy of ``base`` (default: this process's environment) with the DDS transport settings of this project.

    - Loopback-only (the default): the profile of :func:`loopback_profile` in both profile variables,
      ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` (the profile decides), no ``ROS_STATIC_PEERS`` and no
      ``ROS_LOCALHOST_ONLY`` (either would make rmw_fastrtps_cpp add its unrestricted UDP transport).
    - The user's own profile (a profile variable naming another file), or an RMW other than Fast DDS: that
      configuration is kept, with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and no ``ROS_STATIC_PEERS``.
    - ``VPHMPC_DDS_LOCALHOST_ONLY=0``: no profile of ours; ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and
      ``ROS_STATIC_PEERS`` as the user set them (the range ``LOCALHOST`` when unset).

    ``loopback_only``: None decides from ``VPHMPC_DDS_LOCALHOST_ONLY`` and the profile variables as above; True
    applies the profile whatever the user set (the test suite); False is the opt-out. Either is written to
    ``VPHMPC_DDS_LOCALHOST_ONLY`` too, so that the processes started in this environment decide the same.
    """
    env = dict(os.environ if base is None else base)
    if loopback_only is None:
        loopback_only = localhost_only_requested(env)
        user_profile = any(env.get(v) and not _is_loopback_profile(env[v]) for v in PROFILE_VARIABLES)
        keep_user_profile = loopback_only and user_profile
    else:
        keep_user_profile = False
        env[OPT_OUT_VARIABLE] = '1' if loopback_only else '0'  # child processes decide the same way
    ours = {v for v in PROFILE_VARIABLES if env.get(v) and _is_loopback_profile(env[v])}
    # SYSTEM_DEFAULT only with the profile in place: without it Fast DDS would discover by multicast on every interface
    if loopback_only and not keep_user_profile and _uses_fast_dds(env) and loopback_profile().is_file():
        profile = str(loopback_profile())
        env.update(dict.fromkeys(PROFILE_VARIABLES, profile))
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
        env.pop('ROS_STATIC_PEERS', None)
        env.pop('ROS_LOCALHOST_ONLY', None)
        return env
    for variable in ours:  # inherited from a parent that applied the profile: the opt-out drops it
        del env[variable]
    if loopback_only:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env.pop('ROS_STATIC_PEERS', None)
    elif not env.get('ROS_AUTOMATIC_DISCOVERY_RANGE'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def isolated_env(
    domain_id: int, base: Mapping[str, str] | None = None, *, loopback_only: bool | None = None
) -> dict[str, str]:
    """A copy of ``base`` (default: this process's environment) with the DDS settings of :func:`dds_env` and
    ``ROS_DOMAIN_ID=domain_id``: the environment of every node process this project starts.
    """
    env = dds_env(base, loopback_only=loopback_only)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def configure_process_dds(
    environ: MutableMapping[str, str] | None = None, *, loopback_only: bool | None = None
) -> None:
    """Apply :func:`dds_env` in place to ``environ`` (default: ``os.environ``), leaving ``ROS_DOMAIN_ID`` alone.

    For this process's own rclpy contexts: call it before the first one is initialised, since Fast DDS reads its
    profile once per process, at its first participant.
    """
    environ = os.environ if environ is None else environ
    wanted = dds_env(environ, loopback_only=loopback_only)
    for key in [k for k in environ if k not in wanted]:
        del environ[key]
    environ.update(wanted)
