"""The controller names, in one place: which controllers mpc_node has and how each decides.

Two families, which differ in what a ``/vph/status`` is paired with (:mod:`vphmpc_ros.core.pairing`):

- :attr:`Family.HEADING`: the controller follows the desired heading of VPH+; an ``ok`` status pairs with the heading
  and the scan of its stamp, a ``blocked`` one is answered alone. ``vphmpc`` (the MPC of eq. 16, with the guards
  beyond the paper) and ``vph_only`` (the paper's baseline).
- :attr:`Family.SCAN`: the controller decides on the scan itself, towards the goal of ``/goal_pose``; an ``ok`` or
  ``blocked`` status pairs with the scan of its stamp. ``ftg`` and ``dwa``, the benchmark baselines.

The node, the runner, the benchmark, the plots and the demo take their names from here. Pure: no imports beyond the
standard library, so that tools listing names do not load the solvers (the controllers are built by
:func:`vphmpc_ros.core.controllers.build_controller`).
"""

from __future__ import annotations

import enum


class Family(enum.Enum):
    """How a controller decides: on the desired heading of VPH+, or on the scan."""

    HEADING = 'heading'
    SCAN = 'scan'


#: Every controller name and its family, in the order reports list them.
CONTROLLERS: dict[str, Family] = {
    'vphmpc': Family.HEADING,
    'vph_only': Family.HEADING,
    'ftg': Family.SCAN,
    'dwa': Family.SCAN,
}
CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)
DEFAULT_CONTROLLER = 'vphmpc'
#: The controllers with the guards beyond the paper: mpc_node's (path check, recovery) and vph_node's (its
#: ``guards`` parameter: turning mask, concave fallback, stuck places); the others run the VPH+ of the paper.
GUARDED_CONTROLLERS: tuple[str, ...] = ('vphmpc',)
#: The paper's comparison (Figs. 7-9): its baseline, then its method.
PAPER_CONTROLLERS: tuple[str, ...] = ('vph_only', 'vphmpc')


def family_of(name: str) -> Family:
    """The family of controller ``name``; ``ValueError`` naming the parameter ``controller`` for an unknown one."""
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"parameter 'controller': must be one of {CONTROLLER_NAMES}, got {name!r}") from None


def controllers_of(family: Family) -> tuple[str, ...]:
    """The names of the controllers of ``family``, in registry order."""
    return tuple(name for name, f in CONTROLLERS.items() if f is family)
