"""
The monitoring-screen blueprint, a pure function of the settings (built once per logger).

Laid out for a 1600×1000 screen, four columns in three rows:

=====================  =====================  =====================  =====================
probe traces           orbit                  full spectrum          cascade (rpm rows)
status level, regime   Ω/Ω_c margin           orbit / clearance      shaft position
trends (tabs)          Bode                   polar                  events
=====================  =====================  =====================  =====================

The trend tabs hold the direct and 1X amplitudes per probe (shown), the slip speed, the
regime statistics, the speed against Ω_c and the whirl frequency and ratio, and the
friction estimate (its margin is in the Ω/Ω_c view, its Ω_c in the speed tab).
"""

from __future__ import annotations

from typing import Any, List, Optional

from rotor_monitor.viz import plot2d, sdk
from rotor_monitor.viz.columns import TIMELINE
from rotor_monitor.viz.panels.machinery import polar_bounds
from rotor_monitor.viz.settings import VizSettings


def _last(seconds: float) -> Optional[List[Any]]:
    """Visible range of a scrolling strip chart: the last ``seconds`` before the cursor."""
    if not sdk.NUMPY_COPY_OK:
        return None
    rrb = sdk.rrb()
    return [rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
        end=rrb.TimeRangeBoundary.cursor_relative())]


def build_blueprint(settings: VizSettings) -> Any:
    """
    Build the monitoring-screen blueprint.

    Parameters
    ----------
    settings : VizSettings
        Visible histories and the amplitude convention (named in the panel titles).

    Returns
    -------
    rerun.blueprint.Blueprint

    """
    rrb = sdk.rrb()
    amp = settings.amplitude
    ts = rrb.TimeSeriesView
    if sdk.has_state_timeline():
        regime = rrb.StateTimelineView(origin='/regime/state', name='Regime')
    else:
        regime = rrb.TextLogView(origin='/regime/state', name='Regime')
    row1 = rrb.Horizontal(
        ts(origin='/traces', name='Probes X / Y [µm], keyphasor',
           time_ranges=_last(settings.trace_seconds)),
        # Auto-fitted bounds: in rolling the stator yields and the orbit is several
        # clearances wide, so a fixed frame around the clearance would cut it off.
        rrb.Spatial2DView(origin='/orbit',
                          name='Orbit [µm] (y up), 1X ellipse, clearance r0 (red)'),
        rrb.Spatial2DView(origin='/spectrum', name=f'Full spectrum [µm {amp}]',
                          visual_bounds=plot2d.bounds(rrb) if sdk.NUMPY_COPY_OK else None),
        rrb.Spatial2DView(origin='/cascade', name=f'Cascade [µm {amp}], rows: rpm'),
        column_shares=[1, 1, 1, 1])
    row2 = rrb.Horizontal(
        rrb.Vertical(
            ts(origin='/status', name='Status level (0 OK, 1 WARN, 2 ERROR, 3 STALE)',
               axis_y=rrb.ScalarAxis(range=(-0.3, 3.3), zoom_lock=True)
               if sdk.NUMPY_COPY_OK else None),
            regime, row_shares=[2, 1]),
        ts(origin='/margin', name='Speed margin Ω/Ω_c, model disagreement'),
        ts(origin='/clearance', name='Orbit size / clearance, Alert and Danger'),
        rrb.Spatial2DView(origin='/shaft', name='Average shaft position in the clearance '
                                                '[µm]'),
        column_shares=[1, 1, 1, 1])
    trends = rrb.Tabs(
        ts(origin='/probes', name=f'Direct pk-pk and 1X [µm {amp}] per probe'),
        ts(origin='/kinematics', name='Slip speed V_rel [m/s], sticking',
           time_ranges=_last(settings.kinematics_seconds)),
        ts(origin='/regime/stats', name='τ_rel, contact fraction, confidence'),
        ts(origin='/speed', name='Rotor speed vs critical speed Ω_c [rpm]'),
        ts(origin='/whirl', name='Whirl frequency, 1X [Hz]; backward/forward'),
        ts(origin='/friction', name='Friction μ estimate, 95 % interval, typed μ'),
        active_tab=0)
    row3 = rrb.Horizontal(
        trends,
        rrb.Spatial2DView(origin='/bode', name=f'Bode: 1X [µm {amp}] and phase vs rpm',
                          visual_bounds=plot2d.bounds(rrb) if sdk.NUMPY_COPY_OK else None),
        rrb.Spatial2DView(origin='/polar', name='Polar: 1X vector (lag clockwise)',
                          visual_bounds=polar_bounds(rrb) if sdk.NUMPY_COPY_OK else None),
        rrb.TextLogView(origin='/events', name='Events'),
        column_shares=[1, 1, 1, 1])
    return rrb.Blueprint(
        rrb.Vertical(row1, row2, row3, row_shares=[1, 1, 1]),
        rrb.BlueprintPanel(state='collapsed'), rrb.SelectionPanel(state='collapsed'),
        sdk.time_panel(TIMELINE))
