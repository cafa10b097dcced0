import fcntl

import pytest

from vphmpc_ros.ros.env import DOMAIN_RANGE, isolated_env, lock_path, reserve_domain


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


def test_isolated_env_is_localhost_only():
    env = isolated_env(42, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': '10.0.0.1', 'X': '1'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '42'
    assert 'ROS_STATIC_PEERS' not in env
    assert env['X'] == '1'
