# Parameters of the detector node (rub and backward-whirl monitor), see
# docs/detector.md; the machine is in machine.yaml:
#   ros2 run rotor_monitor detector --ros-args \
#       --params-file <share>/config/machine.yaml \
#       --params-file <share>/config/detector.yaml
# (run time) marks the parameters that `ros2 param set` may change while it runs (the
# analysis window restarts); the others are read at start-up only.
# Generated from rotor_monitor.detector.params.DetectorConfig:
#   python -m rotor_monitor.params.files
detector:
  ros__parameters:
    # expected probe sample rate; a stream at another rate is reported (sample_rate_change) and
    # analysed at its own rate [Hz]; range [1, 1e+07] (run time)
    sample_rate_hz: 10000.0
    # largest accepted block (larger ones are refused as malformed_too_large); at most
    # window_length [samples]; range [1, 65536] (run time)
    max_block_size: 4096
    # samples per analysis window [samples]; range [16, 1048576] (run time)
    window_length: 4096
    # fraction of a window shared with the next one; range [0, 0.95] (run time)
    window_overlap: 0.5
    # window function of the spectrum and 1X fit; one of rect, hann, hamming, blackman,
    # blackmanharris, flattop (run time)
    window_function: 'hann'
    # stamp deviation from the expected next sample time tolerated before a gap (or a step back)
    # resets the window [samples]; range [0.01, 1000] (run time)
    max_gap_samples: 0.5
    # relative uncertainty of the probes' scale factor and of e: a sticking V_rel plateau this far
    # (times Omega Rd) from 0 is corrected for, and radii down to R0 (1 - tolerance) may count as
    # contact when sticks prove it; 0: the scale is exact; range [0, 0.2] (run time)
    probe_scale_tolerance: 0.02
    # lower end of the slow-roll speed band in which the runout waveform is captured (keyphasor-
    # locked, per probe) and then subtracted; equal ends: no capture [rpm]; range [0, 1e+06] (run
    # time)
    slow_roll_min_rpm: 0.0
    # upper end of the slow-roll speed band [rpm]; range [0, 1e+06] (run time)
    slow_roll_max_rpm: 0.0
    # rotor revolutions captured in the band before the compensation starts [revolutions]; range
    # [0.5, 1e+06] (run time)
    slow_roll_revolutions: 5.0
    # harmonics 1X ... KX of the runout waveform; range [1, 32] (run time)
    runout_harmonics: 4
    # runout vector to subtract from the start (JSON written by SlowRollCompensator.save); empty:
    # none, or capture in the band (run time)
    runout_file: ''
    # consecutive pure-rolling windows that raise the status to ERROR (sustained dry whip)
    # [windows]; range [1, 100000] (run time)
    dry_whip_windows: 3
    # wall time without a probe block after which the status is STALE [s]; range [0.05, 3600] (run
    # time)
    stale_timeout_s: 2.0
    # wall time an input fault keeps the status raised after its last occurrence [s]; range [0,
    # 3600] (run time)
    fault_hold_s: 5.0
    # shortest wall-time interval between two log lines of one fault kind [s]; range [0, 3600] (run
    # time)
    log_throttle_s: 10.0
    # wall-time interval of /diagnostics (level and regime changes are published at once; 0: after
    # every window) [s]; range [0, 60] (run time)
    diagnostics_period_s: 0.5
    # estimate the rub friction mu from the windows (in its own thread); the model check uses the
    # estimate once the data bound it on both sides, else the typed mu (run time)
    friction_estimation: true
    # directory of the friction estimator's core columns on disk, reused after a restart (files
    # rotor_monitor-column-*.npz, created, never replaced); empty: none
    friction_cache_dir: ''
    # estimate gamma jointly with mu (needs a coast-down onset besides stick-slip windows; costs 16
    # core columns per speed) instead of taking the typed gamma (run time)
    estimate_gamma: false
    # publish the full spectrum of every window on full_spectrum
    publish_spectrum: true
    # publish the whirl/orbit summary of every window on whirl
    publish_whirl: true
    # reliable QoS for probes and rotor_state instead of sensor-data (best effort)
    reliable: false
    # history depth of the probes and rotor_state subscriptions [messages]; range [1, 10000]
    qos_depth: 50
    # Rerun output: 'save' (rerun_path), 'spawn' a viewer, 'connect' (rerun_address), 'serve' the
    # web viewer, or 'off'; one of off, save, spawn, connect, serve
    rerun_mode: 'save'
    # recording file of mode 'save'; if a previous run recorded there, it is kept and this run
    # records to name_<UTC start>.rrd
    rerun_path: 'recordings/rotor_monitor.rrd'
    # viewer address of mode 'connect'
    rerun_address: 'rerun+http://127.0.0.1:9876/proxy'
    # web viewer (HTTP) port of mode 'serve' (0: the SDK default); range [0, 65535]
    rerun_web_port: 0
    # gRPC port of mode 'serve' (0: the SDK default, 9876); range [0, 65535]
    rerun_grpc_port: 0
    # size cap of one recording file; logging goes on in the next file (name.0001.rrd, ...); 0: no
    # cap [MiB]; range [0, 1e+06]
    rerun_max_file_mb: 64.0
    # recording files kept when rotating (oldest deleted) [files]; range [1, 100000]
    rerun_max_files: 16
    # frequency span ±f of the spectrum and cascade views [Hz]; range [1, 1e+07]
    rerun_spectrum_max_hz: 500.0
    # spectra kept in the cascade image [windows]; range [2, 4096]
    rerun_cascade_rows: 120
    # log the cascade image with every n-th view (1: with every view, so it follows the time
    # cursor) [views]; range [1, 100000]
    rerun_cascade_every: 1
    # display density of the probe traces and V_rel: each min/max pair sent stands for at least 2n
    # samples (and for one third of a pixel column of a 350-px panel), so every peak is kept; 1:
    # every sample (the analysis uses all) [samples]; range [1, 100000]
    rerun_trace_stride: 5
    # highest wall-clock rate of the orbit, spectrum and cascade views and, live, of sending queued
    # series (0: every window; mode save sends every 10 s) [Hz]; range [0, 1000]
    rerun_view_rate_hz: 1.0
    # listen address of mode 'serve' (web viewer and gRPC); 127.0.0.1: this machine only; any other
    # address exposes the live data to the network without access control (a warning)
    rerun_bind: '127.0.0.1'
    # amplitude convention of the spectrum, 1X, Bode, polar and cascade displays: 'pk-pk' (whirl-
    # circle diameter, monitoring screens) or '0-pk' (radius); one of pk-pk, 0-pk
    rerun_amplitude: 'pk-pk'
    # Alert setpoint of the orbit size (largest orbit radius / clearance_m): at or above it the
    # status is at least WARN; range [0.01, 100]
    orbit_alert_ratio: 0.8
    # Danger setpoint of the orbit size (largest orbit radius / clearance_m, above
    # orbit_alert_ratio): at or above it the status is ERROR; range [0.01, 100]
    orbit_danger_ratio: 3.0
    # newest samples of a window drawn as the unfiltered orbit [samples]; range [16, 1048576]
    rerun_orbit_points: 1024
