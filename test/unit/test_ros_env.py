import fcntl
import os
import subprocess
from pathlib import Path

import pytest

import vphmpc_ros.ros.env as env_module
from vphmpc_ros.ros.env import (
    DOMAIN_RANGE,
    PROFILE_VARIABLES,
    configure_process_dds,
    dds_env,
    domain_for_run,
    domain_from_environment,
    isolated_env,
    lock_path,
    loopback_profile,
    reserve_domain,
)

ROOT = Path(__file__).resolve().parents[2]
OURS = str(loopback_profile())
DDS_KEYS = (*PROFILE_VARIABLES, 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY')


def is_locked(domain_id: int) -> bool:
    with open(lock_path(domain_id), 'w') as probe:
        try:
            fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        return False


def test_reservations_never_share_a_domain():
    held = [reserve_domain() for _ in range(5)]
    try:
        ids = [r.domain_id for r in held]
        assert len(set(ids)) == 5
        assert all(i in DOMAIN_RANGE for i in ids)
    finally:
        for r in held:
            r.release()


def test_released_domain_is_free_again():
    reservation = reserve_domain()
    with open(lock_path(reservation.domain_id), 'w') as probe:
        with pytest.raises(OSError):
            fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
        reservation.release()
        fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)  # would raise if still held


def test_the_shipped_profile_is_loopback_only():
    text = loopback_profile().read_text()
    assert '<useBuiltinTransports>false</useBuiltinTransports>' in text
    assert '<address>127.0.0.1</address>' in text and '<type>SHM</type>' in text
    assert loopback_profile().parent == ROOT / 'config' / 'dds'  # installed with config/ (setup.py)


def test_isolated_env_is_loopback_only_by_default():
    base = {
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
        'ROS_STATIC_PEERS': '10.0.0.1',
        'ROS_LOCALHOST_ONLY': '1',
        'ROS_DOMAIN_ID': '3',
        'X': '1',
    }
    env = isolated_env(42, base)
    assert [env[v] for v in PROFILE_VARIABLES] == [OURS, OURS]
    # the profile alone decides: LOCALHOST or ROS_LOCALHOST_ONLY would add rmw_fastrtps_cpp's own UDP transport
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert 'ROS_STATIC_PEERS' not in env and 'ROS_LOCALHOST_ONLY' not in env
    assert env['ROS_DOMAIN_ID'] == '42'
    assert env['X'] == '1'
    assert base['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'  # a copy


def test_the_environment_of_a_child_decides_the_same():
    first = isolated_env(42, {'X': '1'})
    assert isolated_env(42, first) == first


def test_the_opt_out_leaves_discovery_to_the_user():
    env = dds_env(
        {'VPHMPC_DDS_LOCALHOST_ONLY': '0', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': 'a'}
    )
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_STATIC_PEERS'] == 'a'
    assert not any(v in env for v in PROFILE_VARIABLES)
    assert dds_env({'VPHMPC_DDS_LOCALHOST_ONLY': '0'})['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    # a profile inherited from a parent that applied it is dropped: the opt-out means no profile of ours
    inherited = dds_env({'VPHMPC_DDS_LOCALHOST_ONLY': '0', PROFILE_VARIABLES[0]: OURS})
    assert PROFILE_VARIABLES[0] not in inherited


def test_a_profile_of_the_users_is_kept_with_localhost_discovery(tmp_path):
    own = tmp_path / 'mine.xml'
    own.write_text('<dds/>')
    env = dds_env({PROFILE_VARIABLES[0]: str(own), 'ROS_STATIC_PEERS': '10.0.0.1'})
    assert env[PROFILE_VARIABLES[0]] == str(own) and PROFILE_VARIABLES[1] not in env
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and 'ROS_STATIC_PEERS' not in env


def test_another_rmw_gets_localhost_discovery_and_no_fast_dds_profile():
    env = dds_env({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert not any(v in env for v in PROFILE_VARIABLES)


def test_forcing_loopback_overrides_the_user_and_tells_the_children(tmp_path):
    own = tmp_path / 'mine.xml'
    own.write_text('<dds/>')
    env = dds_env({'VPHMPC_DDS_LOCALHOST_ONLY': '0', PROFILE_VARIABLES[1]: str(own)}, loopback_only=True)
    assert [env[v] for v in PROFILE_VARIABLES] == [OURS, OURS]
    assert env['VPHMPC_DDS_LOCALHOST_ONLY'] == '1'
    assert dds_env(env) == env


def test_a_bad_opt_out_value_is_named():
    with pytest.raises(ValueError, match="VPHMPC_DDS_LOCALHOST_ONLY='yes'"):
        dds_env({'VPHMPC_DDS_LOCALHOST_ONLY': 'yes'})


def test_configure_process_dds_edits_in_place_and_keeps_the_domain():
    environ = {'ROS_STATIC_PEERS': '10.0.0.1', 'ROS_DOMAIN_ID': '7'}
    configure_process_dds(environ)
    assert 'ROS_STATIC_PEERS' not in environ
    assert environ['ROS_DOMAIN_ID'] == '7' and environ[PROFILE_VARIABLES[0]] == OURS


@pytest.mark.parametrize(('value', 'expected'), [('', None), (' ', None), ('0', 0), ('7', 7), ('232', 232)])
def test_domain_from_environment(value, expected):
    assert domain_from_environment({'ROS_DOMAIN_ID': value}) == expected
    assert domain_from_environment({}) is None


@pytest.mark.parametrize('value', ['abc', '-1', '233', '1.5', '²'])
def test_a_bad_domain_is_named(value):
    with pytest.raises(ValueError, match=f'ROS_DOMAIN_ID={value!r}: expected an integer from 0 to 232'):
        domain_from_environment({'ROS_DOMAIN_ID': value})


def test_the_users_domain_is_taken_and_held_while_free():
    free = reserve_domain()
    free.release()  # a domain no other run holds
    chosen = domain_for_run({'ROS_DOMAIN_ID': str(free.domain_id)})
    try:
        assert chosen.domain_id == free.domain_id and chosen.from_environment
        assert chosen.describe() == f'ROS_DOMAIN_ID={free.domain_id} (from the environment)'
        assert is_locked(free.domain_id)  # not handed to a parallel run meanwhile
        again = domain_for_run({'ROS_DOMAIN_ID': str(free.domain_id)})  # held by another run: used all the same
        assert again.domain_id == free.domain_id
        again.release()
        assert is_locked(free.domain_id)  # releasing the second takes nothing from the first
    finally:
        chosen.release()


def test_without_a_domain_of_the_users_one_is_reserved():
    reservation = domain_for_run({})
    try:
        assert reservation.domain_id in DOMAIN_RANGE and not reservation.from_environment
        assert is_locked(reservation.domain_id)
        assert reservation.describe().startswith(f'ROS_DOMAIN_ID={reservation.domain_id} (reserved')
    finally:
        reservation.release()


def makefile_env(extra: dict[str, str]) -> dict[str, str]:
    """The DDS variables the Makefile exports to its recipes, for a user environment of PATH plus ``extra``."""
    show = 'show-dds-env: ; @env'
    out = subprocess.run(
        ['make', '-s', '--no-print-directory', '-C', str(ROOT), '--eval', show, 'show-dds-env'],
        env={'PATH': os.environ['PATH'], **extra},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    pairs = (line.partition('=') for line in out.splitlines())
    return {k: v for k, _, v in pairs if k in DDS_KEYS}


@pytest.mark.parametrize(
    'user',
    [
        {},
        {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': '10.0.0.1', 'ROS_LOCALHOST_ONLY': '1'},
        {'VPHMPC_DDS_LOCALHOST_ONLY': '0'},
        {'VPHMPC_DDS_LOCALHOST_ONLY': '0', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': 'a'},
        {PROFILE_VARIABLES[0]: '/etc/mine.xml', 'ROS_STATIC_PEERS': '10.0.0.1'},
        {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'},
    ],
)
def test_the_makefile_exports_what_the_tools_apply(user):
    expected = {k: v for k, v in dds_env(user).items() if k in DDS_KEYS}
    assert makefile_env(user) == expected


def test_without_the_profile_file_discovery_stays_localhost(monkeypatch, tmp_path):
    """A missing profile (a broken install) must not leave SYSTEM_DEFAULT, which would multicast on every interface."""
    monkeypatch.setattr(env_module, 'loopback_profile', lambda: tmp_path / 'missing.xml')
    env = dds_env({})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert not any(v in env for v in PROFILE_VARIABLES)
