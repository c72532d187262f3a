# Parameters of the sim node (simulated proximity-probe driver), see docs/sim.md;
# the machine is in machine.yaml:
#   ros2 run rotor_monitor sim --ros-args --params-file <share>/config/machine.yaml \
#       --params-file <share>/config/sim.yaml
# (run time) marks the parameters that `ros2 param set` may change while it runs.
# Generated from rotor_monitor.sim.params.SimConfig: python -m rotor_monitor.params.files
sim:
  ros__parameters:
    # whether the unbalance forcing Ω² acts (false reproduces the paper's analytic rolling results)
    unbalance: true
    # start state: 'backward' (rolling on Σs) or 'forward' (small forward orbit); one of backward,
    # forward
    initial_whirl: 'backward'
    # speed profile: 'constant' (speed_rpm) or 'ramp' (ramp_start_rpm to ramp_end_rpm at
    # ramp_rate_rpm_per_s, then hold); one of constant, ramp (run time)
    profile: 'constant'
    # rotor speed of the constant profile (Ω = ω/ω2) [rpm]; range [0, 1e+06] (run time)
    speed_rpm: 2400.0
    # ramp: speed when the ramp starts [rpm]; range [0, 1e+06] (run time)
    ramp_start_rpm: 300.0
    # ramp: final speed, held afterwards [rpm]; range [0, 1e+06] (run time)
    ramp_end_rpm: 3000.0
    # ramp: rate of speed change (> 0) [rpm/s]; range [0, 1e+06] (run time)
    ramp_rate_rpm_per_s: 300.0
    # probe sample rate [Hz]; range [1, 1e+07]
    sample_rate_hz: 10000.0
    # samples per published block; with best-effort QoS at most 8192 (256 KiB messages), larger
    # blocks need reliable [samples]; range [1, 65536]
    block_size: 2048
    # white Gaussian probe noise, rms per probe [m]; range [0, 1]
    noise_m_rms: 1.0e-06
    # seed of the noise generator (numpy default_rng); range [0, 2147483647]
    noise_seed: 0
    # amplitude of a once-per-revolution runout of the probe track (rotor-fixed) [m]; range [0, 1]
    runout_m: 0.0
    # rotor angle of the runout high spot from the keyphasor mark [deg]; range [-360, 360]
    runout_angle_deg: 0.0
    # scale-factor error of the X probe: it reads (1 + error) times the gap change, as a probe
    # calibrated to a tolerance does (the detector is not told); range [-0.2, 0.2]
    probe_x_scale_error: 0.0
    # scale-factor error of the Y probe; range [-0.2, 0.2]
    probe_y_scale_error: 0.0
    # pacing: 1 real time, > 1 faster, 0 as fast as possible; /clock is published unless it is 1;
    # range [0, 10000]
    rate_factor: 1.0
    # reliable QoS for probes and rotor_state instead of sensor-data (best effort)
    reliable: false
    # history depth of the probes and rotor_state publishers [messages]; range [1, 10000]
    qos_depth: 5
    # simulated time after which the node exits with status 0 (0: run until stopped) [s]; range [0,
    # 1e+09]
    duration_s: 0.0
