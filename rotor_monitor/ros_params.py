"""
ROS parameters of a node from its :class:`~rotor_monitor.node_params.ParamSpec` table.

Descriptors (unit in the description, range, read-only flag), the coercion of the values
``ros2 run`` and parameter files hand over (YAML types) and the declaration of every
parameter from a validated configuration at start-up, shared by the sim and detector nodes.
"""

from __future__ import annotations

from typing import Any, List, Mapping, Type

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rotor_monitor.node_params import ConfigT, ParamSpec

#: Parameters rclpy declares itself; they may appear in parameter files.
ROS_OWN_PARAMS = frozenset({'use_sim_time', 'start_type_description_service'})


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Return the ParameterDescriptor of a parameter: description [unit], range, read_only."""
    unit = f' [{spec.unit}]' if spec.unit else ''
    d = ParameterDescriptor(name=spec.name, description=spec.description + unit,
                            read_only=not spec.runtime)
    notes = []
    if spec.choices:
        notes.append('one of: ' + ', '.join(spec.choices))
    if not spec.runtime:
        notes.append('start-up only')
    d.additional_constraints = '; '.join(notes)
    if isinstance(spec.default, bool) or spec.lo is None:
        return d
    if isinstance(spec.default, int):
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi),
                                        step=1)]
    else:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                     to_value=float(spec.hi), step=0.0)]
    return d


def coerce(spec: ParamSpec, value: Any) -> Any:
    """
    Accept an integer for a floating-point parameter (``mu:=1``), and ``off`` as a string.

    ROS reads ``-p rerun_mode:=off`` as YAML, where a bare ``off`` is the boolean false;
    for a string parameter whose choices include 'off' that can only mean 'off'.
    """
    if isinstance(spec.default, float) and isinstance(value, int) and \
            not isinstance(value, bool):
        return float(value)
    if value is False and isinstance(spec.default, str) and spec.choices and \
            'off' in spec.choices:
        return 'off'
    return value


def coerce_parameters(params: List[Parameter],
                      param_by_name: Mapping[str, ParamSpec]) -> List[Parameter]:
    """Return the parameters of a set request with :func:`coerce` applied (pre-set)."""
    out = []
    for p in params:
        spec = param_by_name.get(p.name)
        if spec is not None and p.type_ in (Parameter.Type.INTEGER, Parameter.Type.BOOL):
            value = coerce(spec, p.value)
            if isinstance(value, float) and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, value)
            elif isinstance(value, str):
                p = Parameter(p.name, Parameter.Type.STRING, value)
        out.append(p)
    return out


def declare_config(node: Node, config_type: Type[ConfigT],
                   param_by_name: Mapping[str, ParamSpec]) -> ConfigT:
    """
    Validate a node's parameter overrides, then declare every parameter with its value.

    Unknown overrides are logged and ignored (the ones rclpy declares itself silently).

    Parameters
    ----------
    node : rclpy.node.Node
        The node, just constructed (``parameter_overrides``, ``--params-file``, ``-p``).
    config_type : type
        The node's configuration class (a :class:`~rotor_monitor.node_params.ParamConfig`).
    param_by_name : mapping of str to ParamSpec
        Its parameter table.

    Returns
    -------
    ConfigT
        The configuration of the overrides, defaults elsewhere.

    Raises
    ------
    ConfigError
        Before any declaration, if a value or combination is invalid.

    """
    overrides = dict(getattr(node, '_parameter_overrides', {}) or {})
    unknown = sorted(set(overrides) - set(param_by_name) - ROS_OWN_PARAMS)
    if unknown:
        node.get_logger().warn(f'ignoring unknown parameter(s): {", ".join(unknown)}')
    values = {n: coerce(param_by_name[n], p.value) for n, p in overrides.items()
              if n in param_by_name}
    cfg = config_type.from_mapping(values)
    for name, value in cfg.as_dict().items():
        node.declare_parameter(name, value, descriptor(param_by_name[name]),
                               ignore_override=True)
    return cfg
