# Controller parameters (tsmc_node and the offline runner). ros__parameters form under the /**
# wildcard: one file serves any node name and namespace. Defaults = the paper's gains and the
# reference robot of docs/model-notes.md; units and ranges in docs/parameters.md. control_rate_hz
# is run-wide (run.yaml).
/**:
  ros__parameters:
    controller: tsmc              # tsmc (paper) | smc (baseline); fixed at start
    gap_threshold: 10             # missing samples tolerated before an observer reset
    discretization: explicit      # explicit (paper) | implicit (backward Euler of the sliding
                                  # terms, docs/implicit-discretization.md); fixed at start
    implicit.disturbance_prediction: true  # implicit TSMC: predict s with the drift and the
                                  # one-step-delayed disturbance estimate (false: y = s_n)
    implicit.disturbance_filter_hz: 0.0  # implicit TSMC with prediction: low-pass cutoff on
                                  # the disturbance estimate [Hz] (0: off)
    implicit.velocity_filter_hz: 0.0  # implicit TSMC with prediction: model-based theta_dot
                                  # estimate, cutoff toward the measurement [Hz] (0: off)
    implicit.sampled_surface: false  # implicit TSMC: sample-consistent surface, for slow
                                  # loops (50 Hz); docs/implicit-discretization.md
    delay_compensation.periods: 0  # implicit TSMC: loop delay to compensate [periods]
                                  # (0: off; N: fixed; -1: measured from applied_state_seq);
                                  # docs/delay-compensation.md
    delay_compensation.history: 16  # commands kept in flight: the largest delay compensated
    delay_compensation.window: 15  # measured delay: most frequent value over these samples

    # The controller's own model of the robot (may differ from the plant's: model mismatch).
    model.shell_mass: 0.3         # m_s [kg]
    model.pendulum_mass: 1.7      # m_p [kg]
    model.shell_radius: 0.10      # rho [m]
    model.pendulum_length: 0.08   # r [m]
    model.shell_inertia: 0.002    # I_A [kg m^2]
    model.gravity: 9.81           # [m/s^2]

    # TSMC + terminal sliding mode disturbance observer (paper section 4).
    tsmc.k: 1000.0
    tsmc.gamma: 10.0
    tsmc.epsilon: 0.8
    tsmc.p0: 7
    tsmc.q0: 9
    tsmc.alpha1: 100.0
    tsmc.beta1: 0.7
    tsmc.p1: 3
    tsmc.q1: 5
    tsmc.p2: 3
    tsmc.q2: 5
    tsmc.delta: 100.0
    tsmc.mu: 0.6
    tsmc.tau: 0.01                # singularity-robust inverse
    tsmc.eta: 1.0e-6              # floor of |s1| in d/dt s1^(p1/q1) [rad]

    # SMC baseline: s = e_dot + lambda e, v_r = -f + y_d_ddot - lambda e_dot - K sign(s).
    smc.lambda: 10.0
    smc.switching_gain: 10.0
    smc.tau: 0.01

    # Options beyond the paper (off: the paper as written).
    boundary_layer.width: 0.0     # sign(x) -> sat(x / width); 0 = off
    position_hold.enabled: false  # shape the reference so the robot holds its start position
    position_hold.kp: 0.07        # [rad theta / rad phi]
    position_hold.kd: 0.05        # [rad theta / (rad/s) phi]
    position_hold.max_offset: 0.15  # [rad]
    position_hold.filter_bandwidth: 30.0  # [rad/s]

    # The controller's output saturation [N m] (the law itself does not know it).
    output.torque_min: -1.0
    output.torque_max: 1.5
