"""
Node parameters: one declaration per parameter, and the text made from it (no ROS).

:mod:`~rotor_monitor.params.spec` declares and validates (:func:`param`,
:class:`ParamConfig`, :class:`ConfigError`); :mod:`~rotor_monitor.params.tables` makes
``--help`` lines, YAML and Markdown from the specs; :mod:`~rotor_monitor.params.files`
says which file of the repository holds which table.
"""

from rotor_monitor.params.spec import (check_value, ConfigError, param, ParamConfig,
                                       ParamSpec, refuse_unknown)

__all__ = ['ConfigError', 'ParamConfig', 'ParamSpec', 'check_value', 'param',
           'refuse_unknown']
