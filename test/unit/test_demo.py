"""make demo's domain: the user's ROS_DOMAIN_ID, else one reserved for both runs, printed first, then restored."""

import os

import pytest

from vphmpc_ros.apps.demo import demo_domain
from vphmpc_ros.apps.runner import RunnerError
from vphmpc_ros.ros.env import DOMAIN_RANGE, domain_for_run


def test_without_a_domain_both_runs_get_one_reserved_and_exported(monkeypatch, capsys):
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    with demo_domain() as domain:
        assert domain in DOMAIN_RANGE
        assert os.environ['ROS_DOMAIN_ID'] == str(domain)  # what run_episode takes for each run
        assert domain_for_run().domain_id == domain  # the runner's view: the same, from the environment
    assert 'ROS_DOMAIN_ID' not in os.environ
    assert capsys.readouterr().out.startswith(f'demo: ROS_DOMAIN_ID={domain} (reserved')


def test_the_users_domain_is_used_and_left_as_it_was(monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', '7')
    with demo_domain() as domain:
        assert domain == 7 and os.environ['ROS_DOMAIN_ID'] == '7'
    assert os.environ['ROS_DOMAIN_ID'] == '7'
    assert capsys.readouterr().out == 'demo: ROS_DOMAIN_ID=7 (from the environment)\n'


def test_a_bad_domain_is_a_runner_error(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '300')
    with pytest.raises(RunnerError, match="ROS_DOMAIN_ID='300'"), demo_domain():
        pass
