# A spherical robot behind a radio link: 50 Hz, 20 ms of command delay with up to 4 ms of
# jitter, 2 % of the commands lost (seeded). Implicit TSMC with the sample-consistent surface and
# the measured delay compensation (docs/delay-compensation.md); the plant's link model
# (docs/architecture.md, "Link model").
/**:
  ros__parameters:
    controller: tsmc
    discretization: implicit
    implicit.disturbance_prediction: true
    implicit.sampled_surface: true
    delay_compensation.periods: -1
    control_rate_hz: 50.0
    horizon: 80.0
    plant:
      substeps: 200
    link:
      command_delay: 0.020
      jitter: 0.004
      loss: 0.02
      seed: 1
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
