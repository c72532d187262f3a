"""
Node parameters declared once, as dataclass fields that carry their spec (no ROS).

A node's configuration is a frozen dataclass derived from :class:`ParamConfig`; each
field is declared with :func:`param` (default, unit, range, run-time flag, description),
or is a field of :class:`rotor_monitor.core.machine.Machine`, whose metadata holds the
unit, range and meaning of the machine parameters that both nodes share.
:meth:`ParamConfig.specs` turns the fields into :class:`ParamSpec` rows, from which the
ROS descriptors (:mod:`rotor_monitor.ros.params`), ``--help``, the YAML files in config/
and the docs' tables (:mod:`rotor_monitor.params.tables`) are made.  An invalid value
raises :class:`ConfigError`, whose message starts with the parameter's name.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
from typing import (Any, ClassVar, Dict, FrozenSet, Iterable, Mapping, Optional, Tuple,
                    Type, TypeVar)

import numpy as np

from rotor_monitor.core.machine import MachineError


class ConfigError(MachineError):
    """
    An invalid parameter value or combination; the message starts with the name.

    Parameters
    ----------
    name : str
        The parameter (or the first one of a combination).
    reason : str
        Why the value is refused.

    """


@dataclass(frozen=True)
class ParamSpec:
    """
    One ROS parameter of a node.

    Attributes
    ----------
    name : str
        Parameter name.
    default : bool, int, float or str
        Default value; its Python type is the parameter type.
    unit : str
        Unit ('' for dimensionless, 'rpm', 'Hz', 'm', 'deg', 's', ...).
    description : str
        One line for the ParameterDescriptor and the docs.
    lo, hi : float or int, optional
        Closed range, also for the descriptor (None: no range).
    runtime : bool
        Whether ``ros2 param set`` may change it while the node runs.
    choices : tuple of str, optional
        Allowed values of a string parameter.

    """

    name: str
    default: Any
    unit: str
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    runtime: bool = False
    choices: Optional[Tuple[str, ...]] = None


def param(default: Any, unit: str = '', description: str = '', lo: Optional[float] = None,
          hi: Optional[float] = None, runtime: bool = False,
          choices: Optional[Tuple[str, ...]] = None) -> Any:
    """
    Declare a node parameter as a dataclass field that carries its spec.

    Parameters
    ----------
    default : bool, int, float or str
        Default value; its Python type is the parameter type.
    unit, description, lo, hi, runtime, choices
        As the attributes of :class:`ParamSpec`.

    Returns
    -------
    dataclasses.Field
        The field, with the spec in its metadata.

    """
    return field(default=default, metadata={
        'unit': unit, 'description': description, 'lo': lo, 'hi': hi, 'runtime': runtime,
        'choices': choices})


#: Accepted types of (integer, floating-point) values: Python only, or also NumPy scalars.
_NUMBER_TYPES = {False: ((int,), (int, float)),
                 True: ((int, np.integer), (int, float, np.number))}


def interval_text(spec: ParamSpec) -> str:
    """Return '[lo, hi]' of a ranged parameter, integers as integers ('[16, 1048576]')."""
    if isinstance(spec.default, int) and not isinstance(spec.default, bool):
        return f'[{int(spec.lo)}, {int(spec.hi)}]'
    return f'[{spec.lo:g}, {spec.hi:g}]'


def check_value(spec: ParamSpec, value: Any, numpy_scalars: bool = False) -> Any:
    """
    Return a value checked against its parameter: type, then choices and range.

    Parameters
    ----------
    spec : ParamSpec
        The parameter; the type of its default is the type wanted.
    value : Any
        The value; an integer is accepted for a floating-point parameter.
    numpy_scalars : bool
        Also accept NumPy integers and numbers (returned as int and float).

    Returns
    -------
    Any
        The value, as float for a floating-point parameter.

    Raises
    ------
    ConfigError
        If the value has the wrong type, is not finite, not one of the choices or out of
        the range.

    """
    ints, numbers = _NUMBER_TYPES[numpy_scalars]
    want = type(spec.default)
    if want is bool:
        if not isinstance(value, bool):
            raise ConfigError(spec.name, f'must be true or false, got {value!r}')
        return value
    if want is int:
        if isinstance(value, bool) or not isinstance(value, ints):
            raise ConfigError(spec.name, f'must be an integer, got {value!r}')
        if numpy_scalars:
            value = int(value)
    elif want is float:
        if isinstance(value, bool) or not isinstance(value, numbers):
            raise ConfigError(spec.name, f'must be a number, got {value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(spec.name, f'must be finite, got {value!r}')
    elif not isinstance(value, str):
        raise ConfigError(spec.name, f'must be a string, got {value!r}')
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(spec.name, f'must be one of {", ".join(spec.choices)}; '
                                     f'got {value!r}')
    if spec.lo is not None and not spec.lo <= value <= spec.hi:
        unit = f' {spec.unit}' if spec.unit else ''
        raise ConfigError(spec.name, f'must be in {interval_text(spec)}{unit}; '
                                     f'got {value!r}')
    return value


def refuse_unknown(names: Iterable[str], param_by_name: Mapping[str, ParamSpec]) -> None:
    """
    Raise :class:`ConfigError` naming the first unknown parameter name, if any.

    Raises
    ------
    ConfigError
        ``'<first>: unknown parameter(s) <all, sorted>'``.

    """
    unknown = sorted(set(names) - set(param_by_name))
    if unknown:
        raise ConfigError(unknown[0], f'unknown parameter(s) {", ".join(unknown)}')


ConfigT = TypeVar('ConfigT', bound='ParamConfig')


class ParamConfig:
    """
    Base of a frozen configuration dataclass whose fields are the parameters of a table.

    Every field is a parameter, declared with :func:`param` or inherited from
    :class:`~rotor_monitor.core.machine.Machine`.  A subclass may set
    ``_runtime_machine`` to the machine fields it can change at run time (the machine's
    own metadata has no run-time flag: that depends on the node), and
    ``_numpy_scalars`` to accept NumPy scalars (see :func:`check_value`); its
    ``__post_init__`` calls :meth:`_check_fields` first.
    """

    _runtime_machine: ClassVar[FrozenSet[str]] = frozenset()
    _numpy_scalars: ClassVar[bool] = False

    @classmethod
    def specs(cls) -> Tuple[ParamSpec, ...]:
        """Return the parameters of this configuration, in field order."""
        cache = cls.__dict__.get('_specs_cache')
        if cache is None:
            cache = tuple(
                ParamSpec(name=f.name, default=f.default, unit=f.metadata['unit'],
                          description=f.metadata['description'], lo=f.metadata['lo'],
                          hi=f.metadata['hi'],
                          runtime=f.metadata.get('runtime', f.name in cls._runtime_machine),
                          choices=f.metadata.get('choices'))
                for f in fields(cls))
            setattr(cls, '_specs_cache', cache)
        return cache

    @classmethod
    def spec_by_name(cls) -> Dict[str, ParamSpec]:
        """Return the parameters by name."""
        return {s.name: s for s in cls.specs()}

    @classmethod
    def runtime_names(cls) -> Tuple[str, ...]:
        """Return the names of the parameters ``ros2 param set`` may change."""
        return tuple(s.name for s in cls.specs() if s.runtime)

    def _check_fields(self) -> None:
        """Check every field against its parameter, in field order; store the results."""
        for spec in self.specs():
            value = check_value(spec, getattr(self, spec.name), self._numpy_scalars)
            object.__setattr__(self, spec.name, value)

    def _check_machine_rules(self) -> None:
        """Check the machine's rules (a subclass of Machine), as a :class:`ConfigError`."""
        try:
            self.check_machine()  # type: ignore[attr-defined]
        except MachineError as exc:
            raise ConfigError(exc.name, exc.reason) from exc

    @classmethod
    def from_mapping(cls: Type[ConfigT], values: Mapping[str, Any]) -> ConfigT:
        """
        Build from a name → value mapping (ROS parameters, YAML), defaults elsewhere.

        Raises
        ------
        ConfigError
            For unknown names or invalid values.

        """
        refuse_unknown(values, cls.spec_by_name())
        return cls(**dict(values))

    def replace(self: ConfigT, **changes: Any) -> ConfigT:
        """Return a validated copy with some values changed."""
        refuse_unknown(changes, self.spec_by_name())
        return replace(self, **changes)

    def as_dict(self) -> Dict[str, Any]:
        """Return every value by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
