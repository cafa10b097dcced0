"""Every controller of the registry (:mod:`vphmpc_ros.core.registry`) built by name, behind one interface
(:mod:`vphmpc_ros.core.control`).
"""

from __future__ import annotations

import dataclasses

from vphmpc_ros.core.baselines import DwaController, FtgController
from vphmpc_ros.core.control import Controller
from vphmpc_ros.core.footprint import vehicle_footprint
from vphmpc_ros.core.guards import GuardedController
from vphmpc_ros.core.mpc import MpcController, MpcParams, VphOnlyController
from vphmpc_ros.core.registry import family_of

SCAN_BASELINES = {'ftg': FtgController, 'dwa': DwaController}


def build_controller(name: str, params: MpcParams, vehicle) -> Controller:
    """The controller ``name`` for ``vehicle`` (a :class:`~vphmpc_ros.core.vehicle.VehicleParams`, whose limits
    ``params`` already holds):

    - ``vphmpc``: the MPC of eq. (16) inside the guards beyond the paper (the path check on the body rectangle
      grown by ``path_clearance`` unless ``path_check`` is off, the obstacle memory and the recovery);
    - ``paper``: the paper's MPC as printed (§II, §III.F): eq. (16) linearised about the straight reference
      (``relinearize`` off), no path check, no recovery, no turning speed law (``min_turning_speed`` raised to
      ``reference_speed``, so v_r·cos(m − θ) never binds); the stopping-distance and goal speed laws stay (ours:
      the paper only calls v_r "the given velocity");
    - ``vph_only``: VPH+ alone, steering by our law (:func:`~vphmpc_ros.core.mpc.vph_only_steering`), without
      guards;
    - ``ftg``, ``dwa``: the scan baselines, at most as fast as ``reference_speed`` (every controller of the
      benchmark has the same top speed), DWA's window spanning one ``sample_time``.

    ``ValueError`` naming the parameter ``controller`` for an unknown name.
    """
    family_of(name)
    if name == 'vphmpc':
        footprint = vehicle_footprint(vehicle, params.path_clearance) if params.path_check else None
        return GuardedController(MpcController(params), footprint, vehicle.laser_x)
    if name == 'paper':
        return MpcController(paper_params(params))
    if name == 'vph_only':
        return VphOnlyController(params)
    if name in SCAN_BASELINES:
        return SCAN_BASELINES[name](vehicle, params.sample_time, params.reference_speed)
    raise ValueError(f"parameter 'controller': {name!r} is in the registry but has no builder")


def paper_params(params: MpcParams) -> MpcParams:
    """``params`` as the ``paper`` controller uses them: linearised about the reference, no turning speed law, no
    path check, no recovery (the last two are also absent because the ``paper`` MPC has no guard layer), the full
    steering rate always (``subgoal_steering_rate`` 1; the paper's VPH+ gives no sub-goal anyway) and §III.F's straight
    reference always (``follow_reference_path`` off).
    """
    return dataclasses.replace(
        params,
        relinearize=False,
        min_turning_speed=params.reference_speed,
        path_check=False,
        recovery_distance=0.0,
        subgoal_steering_rate=1.0,
        follow_reference_path=False,
    )
