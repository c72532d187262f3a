"""
Rerun output of the detector, ROS-free: a monitoring screen for rub and backward whirl.

=====================  ===============================================================
module                 holds
=====================  ===============================================================
``sdk``                every difference between the supported rerun-sdk versions
``settings``           :class:`VizSettings`, validated once
``sink``               recording streams, file rotation; ``server``: mode 'serve'
``blueprint``          the screen layout, a pure function of the settings
``columns``            the ``stamp``/``rpm`` timelines and the column queue
``panels/*``           one module per group of panels (orbit, spectrum, machinery,
                       status, trends, friction)
``plot2d``             plots with labelled axes in 2D views (spectrum, Bode, polar)
``logger``             :class:`RerunLogger`, the facade the detector calls
``screenshot``         ``python -m rotor_monitor.viz.screenshot``: pictures of a recording
=====================  ===============================================================
"""

from rotor_monitor.viz.columns import RPM_TIMELINE, TIMELINE
from rotor_monitor.viz.logger import MAX_BUFFERED, RerunLogger
from rotor_monitor.viz.sdk import sdk_version, version_tuple
from rotor_monitor.viz.settings import (AMPLITUDES, DEFAULT_ADDRESS, is_bind_address,
                                        is_loopback, MODES, validate_settings, VizSettings)
from rotor_monitor.viz.sink import APPLICATION_ID, rotated_path, SAVE_FLUSH_S
from rotor_monitor.viz.style import viridis
from rotor_monitor.viz.view import ellipse_points, FrictionView, probe_1x, WindowView

__all__ = [
    'AMPLITUDES', 'APPLICATION_ID', 'DEFAULT_ADDRESS', 'ellipse_points', 'FrictionView',
    'is_bind_address',
    'is_loopback',
    'MAX_BUFFERED', 'MODES', 'probe_1x', 'RerunLogger', 'rotated_path', 'RPM_TIMELINE',
    'SAVE_FLUSH_S', 'sdk_version', 'TIMELINE', 'validate_settings', 'version_tuple',
    'viridis', 'VizSettings', 'WindowView',
]
