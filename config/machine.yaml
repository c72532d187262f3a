# The monitored machine, for every node given this file (the sim and the detector):
#   ros2 run rotor_monitor sim --ros-args --params-file <share>/config/machine.yaml
# The machine in SI plus the model's coefficients (docs/model.md); defaults: the
# paper's base set (beta 0.04, zeta 0.05, gamma 0.05, mu 0.2, R0 1.05, Rd 21) on
# f_n = 100 Hz and e = 0.2 mm, probes at 45/135 deg. (run time) marks what a node may
# change while it runs: the detector all but machine_name, the sim mu and gamma.
# Generated from rotor_monitor.core.machine.Machine:
#   python -m rotor_monitor.params.files
/**:
  ros__parameters:
    # hardware_id of the diagnostics (machine name)
    machine_name: 'rotor_sim'
    # f_n = ω2/2π, natural frequency of the rotor on the stator at zero clearance [Hz]; range [0.1,
    # 100000]
    natural_frequency_hz: 100.0
    # mass eccentricity e; lengths are R = r/e [m]; range [1e-09, 1]
    eccentricity_m: 0.0002
    # radial clearance r0 (R0 = r0/e) [m]; range [1e-09, 1]
    clearance_m: 0.00021
    # disk radius at the contact r_d (Rd = r_d/e), > clearance_m [m]; range [1e-09, 10]
    disk_radius_m: 0.0042
    # shaft/contact stiffness ratio β = k_s/k_b; range [0, 100]
    beta: 0.04
    # damping ratio ζ, 2ζ = c_s/sqrt(m k_b); range [0, 10]
    zeta: 0.05
    # cross-coupling stiffness ratio γ = Q_s/k_b; range [0, 10]
    gamma: 0.05
    # Coulomb friction coefficient μ at the rub; range [0, 10]
    mu: 0.2
    # X probe axis, counterclockwise from +x of rotor_probe_plane [deg]; range [-360, 360]
    probe_x_angle_deg: 45.0
    # Y probe axis, counterclockwise from +x; not parallel to the X probe [deg]; range [-360, 360]
    probe_y_angle_deg: 135.0
    # linear range of each proximity probe, gapped at its middle: readings are linear within half
    # of it either side of the set gap and clip beyond (a 25 mm probe by default; an 8 mm probe:
    # 2e-3) [m]; range [1e-06, 10]
    probe_linear_range_m: 0.0127
