"""Every controller of the registry (:mod:`vphmpc_ros.core.registry`) built by name, behind one interface
(:mod:`vphmpc_ros.core.control`).
"""

from __future__ import annotations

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
    - ``vph_only``: the paper's baseline, without guards;
    - ``ftg``, ``dwa``: the scan baselines, at most as fast as ``reference_speed`` (every controller of the
      benchmark has the same top speed), DWA's window spanning one ``sample_time``.

    ``ValueError`` naming the parameter ``controller`` for an unknown name.
    """
    family_of(name)
    if name == 'vphmpc':
        footprint = vehicle_footprint(vehicle, params.path_clearance) if params.path_check else None
        return GuardedController(MpcController(params), footprint, vehicle.laser_x)
    if name == 'vph_only':
        return VphOnlyController(params)
    if name in SCAN_BASELINES:
        return SCAN_BASELINES[name](vehicle, params.sample_time, params.reference_speed)
    raise ValueError(f"parameter 'controller': {name!r} is in the registry but has no builder")
