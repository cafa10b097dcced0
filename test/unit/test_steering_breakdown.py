"""``tools/steering_breakdown.py``: the forward steering changes split by the command that made them, on a hand-made
sequence of commands whose changes are known.
"""

from __future__ import annotations

import math

import pytest
from project_tools import load_tool


@pytest.fixture(scope='module')
def tool():
    return load_tool('steering_breakdown')


def test_each_forward_change_is_charged_to_the_later_command_and_reversing_pairs_are_left_out(tool):
    # commands 0..5; steering in degrees; command 3 reverses, so the pairs (2, 3) and (3, 4) are not forward steps
    speed = [1.0, 1.0, 1.0, -0.3, 1.0, 1.0]
    steering = [math.radians(d) for d in (0.0, 3.0, 7.0, 7.0, -2.0, 2.0)]
    classes = ['tracking', 'tracking', 'tracking, sub-goal', 'recovery', 'turn-round', 'turn-round']
    limit_step = math.radians(4.2)  # at the limit: |Δδ| >= 0.9 · 4.2 = 3.78 deg
    part = tool.breakdown(speed, steering, classes, limit_step)
    # forward pairs: (0, 1) +3 deg -> tracking; (1, 2) +4 deg -> sub-goal; (4, 5) +4 deg -> turn-round
    assert part.steps == {'tracking': 1, 'tracking, sub-goal': 1, 'turn-round': 1, 'recovery': 0, 'other': 0}
    assert part.squares['tracking'] == pytest.approx(9.0)
    assert part.squares['tracking, sub-goal'] == pytest.approx(16.0)
    assert part.squares['turn-round'] == pytest.approx(16.0)
    assert part.squares['recovery'] == 0.0
    assert part.rms == pytest.approx(math.sqrt(41.0 / 3.0))
    assert (part.at_limit_steps, part.at_limit_squares) == (2, pytest.approx(32.0))


def test_no_forward_step_gives_no_rms(tool):
    part = tool.breakdown([-0.3, -0.3, 0.0], [0.0, 0.1, 0.2], ['recovery'] * 3, 0.16)
    assert part.total_steps == 0 and math.isnan(part.rms)


def test_command_classes(tool):
    assert tool.command_class('mpc', False, False) == 'tracking'
    assert tool.command_class('mpc', True, False) == 'tracking, sub-goal'
    assert tool.command_class('recovery', True, True) == 'turn-round'
    assert tool.command_class('recovery', False, False) == 'recovery'
    assert tool.command_class('brake', True, False) == 'other'


def test_arrays_of_different_lengths_are_refused(tool):
    with pytest.raises(ValueError, match='one length'):
        tool.breakdown([1.0, 1.0], [0.0], ['tracking', 'tracking'], 0.1)
