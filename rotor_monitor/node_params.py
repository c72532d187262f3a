"""
Parameter tables of the nodes and the configurations validated against them, without ROS.

Each node lists its parameters once, as a tuple of :class:`ParamSpec` (default, unit,
range, whether it may change at run time); the node declares its ROS parameters from it
(:mod:`rotor_monitor.ros_params`), and its frozen configuration dataclass derives from
:class:`ParamConfig`, which checks every field against the table and builds, copies and
lists configurations by parameter name.  An invalid value raises :class:`ConfigError`,
whose message starts with the parameter's name.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math
from typing import Any, ClassVar, Dict, Iterable, Mapping, Optional, Tuple, Type, TypeVar

import numpy as np


class ConfigError(ValueError):
    """
    An invalid parameter value or combination; the message starts with the name.

    Parameters
    ----------
    name : str
        The parameter (or the first one of a combination).
    reason : str
        Why the value is refused.

    """

    def __init__(self, name: str, reason: str) -> None:
        """Build the message ``'<name>: <reason>'``."""
        super().__init__(f'{name}: {reason}')
        self.name = name
        self.reason = reason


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


#: Accepted types of (integer, floating-point) values: Python only, or also NumPy scalars.
_NUMBER_TYPES = {False: ((int,), (int, float)),
                 True: ((int, np.integer), (int, float, np.number))}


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
        raise ConfigError(spec.name, f'must be in [{spec.lo:g}, {spec.hi:g}]{unit}; '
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

    A subclass sets ``_params`` to its name → :class:`ParamSpec` table (and
    ``_numpy_scalars`` to accept NumPy scalars, see :func:`check_value`), and calls
    :meth:`_check_fields` first in its ``__post_init__``.
    """

    _params: ClassVar[Mapping[str, ParamSpec]] = {}
    _numpy_scalars: ClassVar[bool] = False

    def _check_fields(self) -> None:
        """Check every field against its parameter, in field order; store the results."""
        for f in fields(self):
            value = check_value(self._params[f.name], getattr(self, f.name),
                                self._numpy_scalars)
            object.__setattr__(self, f.name, value)

    @classmethod
    def from_mapping(cls: Type[ConfigT], values: Mapping[str, Any]) -> ConfigT:
        """
        Build from a name → value mapping (ROS parameters, YAML), defaults elsewhere.

        Raises
        ------
        ConfigError
            For unknown names or invalid values.

        """
        refuse_unknown(values, cls._params)
        return cls(**dict(values))

    def replace(self: ConfigT, **changes: Any) -> ConfigT:
        """Return a validated copy with some values changed."""
        refuse_unknown(changes, self._params)
        return replace(self, **changes)

    def as_dict(self) -> Dict[str, Any]:
        """Return every value by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
