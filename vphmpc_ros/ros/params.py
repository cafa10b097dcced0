"""Declaring, validating and updating node parameters: the one way every node of this package does it.

A node lists its parameters as :class:`ParamSpec` entries, calls :func:`declare_params` once (each parameter gets
a ``ParameterDescriptor`` with description, unit and a ``FloatingPointRange``/``IntegerRange``), and converts the
values into its core's dataclass with a ``build`` function that raises ``ValueError`` naming the parameter.
:func:`install_validating_callback` re-runs the same ``build`` on every run-time change and rejects the change when
it fails, so start-up and run time share one validation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node


class ParameterError(ValueError):
    """A parameter value is invalid; the message names the parameter."""


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: name, default, description, unit and optional inclusive range."""

    name: str
    default: Any
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """The ``ParameterDescriptor`` announced for this parameter."""
        unit = f' [{self.unit}]' if self.unit else ''
        desc = ParameterDescriptor(description=f'{self.description}{unit}', read_only=self.read_only)
        if self.low is not None and self.high is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [
                    FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)
                ]
        return desc

    def check(self, value: Any) -> Any:
        """Check type and range of ``value``; raise :class:`ParameterError` naming the parameter."""
        if isinstance(self.default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, type(self.default)) or (isinstance(value, bool) != isinstance(self.default, bool)):
            raise ParameterError(f'parameter {self.name!r}: expected {type(self.default).__name__}, got {value!r}')
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if value != value:  # NaN
                raise ParameterError(f'parameter {self.name!r}: NaN is not allowed')
            if self.low is not None and value < self.low:
                raise ParameterError(f'parameter {self.name!r}: {value} is below its minimum {self.low}')
            if self.high is not None and value > self.high:
                raise ParameterError(f'parameter {self.name!r}: {value} is above its maximum {self.high}')
        return value


def declare_params(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every spec on ``node`` (range checks off, so that :meth:`ParamSpec.check` gives the message)
    and return the checked values by name. Raises :class:`ParameterError` for an invalid value.
    """
    values = {}
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, spec.descriptor(), ignore_override=False)
        values[spec.name] = spec.check(node.get_parameter(spec.name).value)
    return values


def install_validating_callback(
    node: Node, specs: Sequence[ParamSpec], build: Callable[[dict[str, Any]], Any], apply: Callable[[Any], None]
) -> None:
    """Accept a run-time parameter change only if every changed value passes its spec and ``build`` succeeds
    on the merged values; then hand the built object to ``apply``.
    """
    by_name = {s.name: s for s in specs}

    def on_set(params) -> SetParametersResult:
        merged = {name: node.get_parameter(name).value for name in by_name}
        try:
            for p in params:
                if p.name in by_name:
                    merged[p.name] = by_name[p.name].check(p.value)
            built = build(merged)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        apply(built)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def undeclared_overrides(node: Node) -> list[str]:
    """The names of the parameter overrides ``node`` was started with (``-p NAME:=VALUE``, a ``--params-file``) that
    it does not declare, sorted. ROS ignores such an override without a word; a node of this package calls it a
    configuration error (:func:`vphmpc_ros.ros.node_main.run_node`), so a misspelt parameter cannot pass unseen.
    """
    # rclpy keeps the overrides of the command line and the files in this (private) mapping, by parameter name
    overrides = getattr(node, '_parameter_overrides', {})
    return sorted(name for name in overrides if not node.has_parameter(name))


def check_overrides(node: Node) -> None:
    """Raise :class:`ParameterError` naming the first override ``node`` does not declare (see
    :func:`undeclared_overrides`).
    """
    unknown = undeclared_overrides(node)
    if unknown:
        more = f' (and {", ".join(map(repr, unknown[1:]))})' if len(unknown) > 1 else ''
        raise ParameterError(
            f'parameter {unknown[0]!r}{more}: not a parameter of {node.get_name()} '
            f'(`ros2 param list /{node.get_name()}` lists them)'
        )
