# Parameters of the sim node (simulated proximity-probe driver), see docs/sim.md.
# ros2 run rotor_monitor sim --ros-args --params-file <share>/rotor_monitor/config/sim.yaml
# Defaults: the paper's base set (beta 0.04, zeta 0.05, gamma 0.05, mu 0.2, R0 1.05,
# Rd 21) on f_n = 100 Hz and e = 0.2 mm, at Omega = 0.4 (2400 rpm); (run time) marks
# the parameters that `ros2 param set` may change while the node runs.
sim:
  ros__parameters:
    # hardware_id of the diagnostics (machine name)
    machine_name: 'rotor_sim'
    # f_n = ω2/2π, natural frequency of the rotor on the stator at zero clearance [Hz]
    natural_frequency_hz: 100.0
    # mass eccentricity e; lengths are R = r/e [m]
    eccentricity_m: 0.0002
    # radial clearance r0 (R0 = r0/e) [m]
    clearance_m: 0.00021
    # disk radius at the contact r_d (Rd = r_d/e), > clearance_m [m]
    disk_radius_m: 0.0042
    # shaft/contact stiffness ratio β = k_s/k_b
    beta: 0.04
    # damping ratio ζ, 2ζ = c_s/sqrt(m k_b)
    zeta: 0.05
    # cross-coupling stiffness ratio γ = Q_s/k_b (run time)
    gamma: 0.05
    # Coulomb friction coefficient μ at the rub (run time)
    mu: 0.2
    # whether the unbalance forcing Ω² acts (false reproduces the paper's analytic rolling
    # results)
    unbalance: true
    # start state: 'backward' (rolling on Σs) or 'forward' (small forward orbit)
    initial_whirl: 'backward'
    # speed profile: 'constant' (speed_rpm) or 'ramp' (ramp_start_rpm to ramp_end_rpm at
    # ramp_rate_rpm_per_s, then hold) (run time)
    profile: 'constant'
    # rotor speed of the constant profile (Ω = ω/ω2) [rpm] (run time)
    speed_rpm: 2400.0
    # ramp: speed when the ramp starts [rpm] (run time)
    ramp_start_rpm: 300.0
    # ramp: final speed, held afterwards [rpm] (run time)
    ramp_end_rpm: 3000.0
    # ramp: rate of speed change (> 0) [rpm/s] (run time)
    ramp_rate_rpm_per_s: 300.0
    # probe sample rate [Hz]
    sample_rate_hz: 10000.0
    # samples per published block [samples]
    block_size: 2048
    # X probe axis, counterclockwise from +x of rotor_probe_plane [deg]
    probe_x_angle_deg: 45.0
    # Y probe axis, counterclockwise from +x; orthogonal to the X probe (±90°) [deg]
    probe_y_angle_deg: 135.0
    # white Gaussian probe noise, rms per probe [m]
    noise_m_rms: 1.0e-06
    # seed of the noise generator (numpy default_rng)
    noise_seed: 0
    # amplitude of a once-per-revolution runout of the probe track (rotor-fixed) [m]
    runout_m: 0.0
    # rotor angle of the runout high spot from the keyphasor mark [deg]
    runout_angle_deg: 0.0
    # pacing: 1 real time, > 1 faster, 0 as fast as possible; /clock is published unless it is 1
    rate_factor: 1.0
    # reliable QoS for probes and rotor_state instead of sensor-data (best effort)
    reliable: false
    # history depth of the probes and rotor_state publishers [messages]
    qos_depth: 5
    # simulated time after which the node exits with status 0 (0: run until stopped) [s]
    duration_s: 0.0
