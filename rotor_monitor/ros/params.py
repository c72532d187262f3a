"""
ROS parameters of a node from its configuration class (:mod:`rotor_monitor.params`).

Descriptors (unit in the description, range, read-only flag), the coercion of the values
``ros2 run`` and parameter files hand over (YAML types), the declaration of every
parameter from a validated configuration at start-up, and the checks of a run-time
change, shared by the sim and detector nodes.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Optional, Type

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rotor_monitor.params.spec import ConfigError, ConfigT, ParamSpec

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


#: What a node passes to rclpy's Node: its overrides become parameters that
#: :func:`declare_config` can read through the public API (and then re-declares).
NODE_OPTIONS = {'automatically_declare_parameters_from_overrides': True}


def declare_config(node: Node, config_type: Type[ConfigT]) -> ConfigT:
    """
    Validate a node's parameter overrides, then declare every parameter with its value.

    The node must be built with :data:`NODE_OPTIONS`: rclpy then declares each override
    (``parameter_overrides``, ``--params-file``, ``-p``) as an untyped parameter, which is
    read, validated and re-declared here with its descriptor.  Unknown overrides are
    logged and undeclared (the ones rclpy declares itself are left alone).

    Parameters
    ----------
    node : rclpy.node.Node
        The node, just constructed.
    config_type : type
        The node's configuration class (a :class:`~rotor_monitor.params.ParamConfig`).

    Returns
    -------
    ConfigT
        The configuration of the overrides, defaults elsewhere.

    Raises
    ------
    ConfigError
        Before any parameter of the table is declared, if a value or combination is
        invalid.

    """
    specs = config_type.spec_by_name()
    given = {n: p for n, p in node.get_parameters_by_prefix('').items()
             if n not in ROS_OWN_PARAMS}
    unknown = sorted(set(given) - set(specs))
    if unknown:
        node.get_logger().warn(f'ignoring unknown parameter(s): {", ".join(unknown)}')
    values = {n: coerce(specs[n], p.value) for n, p in given.items() if n in specs}
    cfg = config_type.from_mapping(values)
    for name in given:
        node.undeclare_parameter(name)
    for name, value in cfg.as_dict().items():
        node.declare_parameter(name, value, descriptor(specs[name]), ignore_override=True)
    return cfg


def refusal(params: List[Parameter], current: ConfigT) -> Optional[str]:
    """
    Return why a run-time change would be refused, or None if it is valid.

    Parameters
    ----------
    params : list of rclpy.parameter.Parameter
        The change (other names than the table's are ignored).
    current : ParamConfig
        The configuration in force.

    Returns
    -------
    str or None
        ``'<name>: <reason>'``; a start-up-only parameter is named as read-only, and a
        combination that another parameter refuses also names the change.

    """
    specs = current.spec_by_name()
    names = [p.name for p in params if p.name in specs]
    fixed = [n for n in names if not specs[n].runtime]
    if fixed:  # read_only refuses these already; keep the reason explicit
        return f'{fixed[0]}: can only be set at start-up (read-only)'
    try:
        candidate(params, current)
    except ConfigError as exc:
        if exc.name in names:
            return str(exc)
        changed = ', '.join(f'{p.name}={p.value!r}' for p in params if p.name in names)
        return f'{exc} (refused change: {changed})'
    return None


def candidate(params: List[Parameter], current: ConfigT) -> ConfigT:
    """Return the configuration a change would give (validated; ConfigError if not)."""
    specs = current.spec_by_name()
    changes: Dict[str, Any] = {p.name: p.value for p in params if p.name in specs}
    return current.replace(**changes)


def changed_text(params: List[Parameter], specs: Mapping[str, ParamSpec]) -> str:
    """Return 'name=value, ...' of the table's parameters in a change."""
    return ', '.join(f'{p.name}={p.value}' for p in params if p.name in specs)
