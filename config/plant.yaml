# Simulated plant (pdsr_sim.simulator.PlantConfig, pdsr_sim.disturbances.DisturbanceConfig).
# The run-wide keys (control_rate_hz, horizon, mode, min_subscribers) are in run.yaml.
/**:
  ros__parameters:
    plant:
      model_variant: full      # full (corrected) | paper (eqs 12-13 as printed) | reduced (eqs 34-35)
      substeps: 10             # RK4 substeps per period (1e-4 s at 1 kHz)
      initial_theta: 0.0       # [rad]
      initial_theta_dot: 0.0   # [rad/s]
      initial_phi: 0.0         # [rad]
      initial_phi_dot: 0.0     # [rad/s]
      command_timeout: 0.1     # [s] realtime watchdog: a command received longer ago is stale
      max_command_age: 125     # [periods] realtime watchdog: a command answering a state more
                               # than this many periods old is stale
      commander: ""            # node name whose commands alone are accepted; "" = the first
                               # publisher of a valid command
      safe_torque: 0.0         # [N m] applied without a valid fresh command (within actuator.*)
      max_command_magnitude: 1000000.0  # [N m] plausibility bound: beyond it (or NaN/inf) a command
                                   # is rejected and counted, the safe torque applied
      pose_rate_hz: 50.0       # [Hz] plant_node's pose topic (every round(rate / this)-th state)
    sensor:                    # what plant_state reports (pdsr_sim.sensors); all 0 = perfect (default)
      seed: 0                  # numpy default_rng seed of the noise (4 draws per sample, fixed order)
      theta_noise_std: 0.0     # [rad] Gaussian noise std on theta
      theta_dot_noise_std: 0.0 # [rad/s]
      phi_noise_std: 0.0       # [rad]
      phi_dot_noise_std: 0.0   # [rad/s]
      quantization_step: 0.0   # [rad] encoder resolution of theta and phi (nearest count, after the noise)
      delay_periods: 0         # plant_state at step n reports the reading of step n - k (first one before)
      # With any of these on, plant_node also publishes the true state on plant_truth.
    link:                      # a radio between controller and plant (pdsr_sim.link); all 0 = none (default)
      command_delay: 0.0       # [s] the command answering state k arrives at t_k + state_delay + command_delay + jitter draw
      state_delay: 0.0         # [s] (folded into the command's arrival; the state's stamp stays t_k)
      jitter: 0.0              # [s] extra delay per command, uniform in [0, jitter)
      loss: 0.0                # share of commands lost, in [0, 1)
      seed: 0                  # numpy default_rng seed (2 draws per command: loss, jitter)
    disturbance:
      type: paper              # paper | none | constant | sinusoid
      injection: matched       # matched: motor torque d / g(theta) | theta: theta-only force
      # constant: d = offset; sinusoid: d = offset + amplitude sin(angular_frequency t + phase)
      # [rad/s^2 of theta_ddot]; these defaults are the paper's 3 + 2 sqrt(2) sin(sqrt(3) t / 2 + pi / 6)
      offset: 3.0
      amplitude: 2.8284271247461903
      angular_frequency: 0.8660254037844386
      phase: 0.5235987755982988
