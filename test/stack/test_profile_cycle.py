"""``tools/profile_cycle.py``'s in-process loop drives the episode the stack drives over DDS: on a shipped BARN world
whose outcome hangs on the float32 rounding of the messages, and on an MRPB test following its global path (a new
goal at each waypoint), the loop ends as ``vphmpc-run``'s lock-step run does, at the same sim time.

``barn_286``: with the commands left unrounded (rclpy keeps the Python float of a float32 field until it serialises
it) the loop's car was ~1e-8 m off the stack's after 0.45 s, its gap approach decided otherwise on a later scan, and
the loop reached the goal in 9.43 s where the stack ends ``stuck`` (main ``7ed4d60``).

``mrpb_office01add_3``, waypoints every 3 m: sim_node sends a new waypoint's goal after the scan of its cycle, and
vph_node answers that scan with the goal it has, then takes the new one (its stuck places and gap approach begin
anew). The loop gave the new goal to the scan of its cycle, without that reset, and reached the goal in 47.42 s
where the stack ends ``stuck`` at 44.75 s (main ``44b603c``).

``mrpb_room02_3`` with ``--seed 2``: the laser noise of another seed changes the episode (a timeout at 46 s where
seeds 0 and 1 reach in 24 s); the loop takes the seed as the bench does.
"""

from __future__ import annotations

import pytest
from project_tools import load_tool

from vphmpc_ros.apps.runner import EpisodeConfig, run_episode
from vphmpc_ros.bench.barn import barn_dir
from vphmpc_ros.bench.mrpb import mrpb_dir
from vphmpc_ros.bench.suites import barn_suite, mrpb_suite, write_scenario

pytestmark = pytest.mark.stack


def profile_cycle():
    """The tool as a module."""
    return load_tool('profile_cycle')


def scenario_of(kind: str, name: str) -> dict:
    """A BARN world as the bench runs it, or an MRPB test following its global path every 3 m (the bench's
    ``--mrpb-global-path 3``)."""
    if kind == 'barn':
        (scenario,) = barn_suite(barn_dir(), 'barn', names=(name,)).scenarios
    else:
        (scenario,) = mrpb_suite(mrpb_dir(), 'mrpb', names=(name,), global_path=3.0).scenarios
        assert len(scenario['waypoints']) > 2, 'the test follows no global path'
    return scenario


# room02_3 with the laser noise of seed 2 times out (46 s) where seeds 0 and 1 reach in 24 s: the loop must use
# the seed it is given
@pytest.mark.parametrize(
    ('kind', 'name', 'seed'), [('barn', 'barn_286', 0), ('mrpb', 'mrpb_office01add_3', 0), ('mrpb', 'mrpb_room02_3', 2)]
)
def test_the_in_process_loop_ends_the_episode_as_the_stack_does(tmp_path, kind, name, seed):
    path = write_scenario(scenario_of(kind, name), tmp_path / f'{name}.yaml')
    tool = profile_cycle()
    trace: list = []
    loop = tool.episode(path, tool.StageClock(), None, seed, trace)
    stack = run_episode(
        EpisodeConfig(
            scenario=str(path), controller='vphmpc', log_dir=str(tmp_path / 'run'), wall_timeout=240.0, seed=seed
        )
    )
    assert stack.missed_deadlines == 0, 'a missed lock-step deadline changes the stack run'
    # the times to rounding: the loop counts cycles, the stack sums its clock (20.9 against 20.900000000000002 s)
    assert (loop['outcome'], loop['time']) == (stack.outcome, pytest.approx(stack.time, abs=1e-9)), (loop, stack.error)
    # the trace: one row per cycle that sent a command, as --trace writes it and steering_breakdown reads it
    assert len(trace) == loop['cycles'] and all(len(row) == len(tool.TRACE_COLUMNS) for row in trace)
    tool.write_trace(tmp_path / 'trace.tsv', trace)
    speed, steering, _ = load_tool('steering_breakdown').read_trace(tmp_path / 'trace.tsv')
    column = tool.TRACE_COLUMNS.index
    assert speed.tolist() == [row[column('command_speed')] for row in trace]
    assert steering.tolist() == [row[column('command_steering')] for row in trace]
