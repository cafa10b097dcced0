"""The controller names, in one place: which controllers mpc_node has and how each decides.

Two families, which differ in what a ``/vph/status`` is paired with (:mod:`vphmpc_ros.core.pairing`):

- :attr:`Family.HEADING`: the controller follows the desired heading of VPH+; an ``ok`` status pairs with the heading
  and the scan of its stamp, a ``blocked`` one is answered alone. ``vphmpc`` (ours: the MPC of eq. 16 re-linearised,
  with the guards beyond the paper, on our reading of VPH+), ``paper`` (the paper's method as printed: the
  paper-literal VPH+ and the MPC of eq. 16 linearised about the reference, no guards) and ``vph_only`` (VPH+ alone,
  steering by our law: the paper does not say how its baseline steers).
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
    'paper': Family.HEADING,
    'vph_only': Family.HEADING,
    'ftg': Family.SCAN,
    'dwa': Family.SCAN,
}
CONTROLLER_NAMES: tuple[str, ...] = tuple(CONTROLLERS)
DEFAULT_CONTROLLER = 'vphmpc'
#: The controllers with the guards beyond the paper: mpc_node's (path check, recovery) and vph_node's (its
#: ``guards`` parameter: turning mask, concave fallback, stuck places); the others run the VPH+ of the paper
#: (``vph_only``, ``ftg`` and ``dwa`` on our variant with its documented exemptions, ``paper`` on the printed one).
GUARDED_CONTROLLERS: tuple[str, ...] = ('vphmpc',)
#: The demo's comparison (Figs. 7-9): the paper's baseline (VPH+ alone), the paper's method, then ours.
PAPER_CONTROLLERS: tuple[str, ...] = ('vph_only', 'paper', 'vphmpc')
#: The VPH+ variant (``vphmpc_ros.core.vph.VphParams.variant``, vph_node's ``variant``) each controller runs on;
#: every controller not named here runs on the default, ``'ours'``.
VPH_VARIANTS: dict[str, str] = {'paper': 'paper'}
DEFAULT_VPH_VARIANT = 'ours'


def family_of(name: str) -> Family:
    """The family of controller ``name``; ``ValueError`` naming the parameter ``controller`` for an unknown one."""
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"parameter 'controller': must be one of {CONTROLLER_NAMES}, got {name!r}") from None


def vph_variant_of(name: str) -> str:
    """The VPH+ variant controller ``name`` runs on (what vphmpc-run and the launch file give vph_node);
    ``ValueError`` naming the parameter ``controller`` for an unknown name.
    """
    family_of(name)
    return VPH_VARIANTS.get(name, DEFAULT_VPH_VARIANT)


def controllers_of(family: Family) -> tuple[str, ...]:
    """The names of the controllers of ``family``, in registry order."""
    return tuple(name for name, f in CONTROLLERS.items() if f is family)
