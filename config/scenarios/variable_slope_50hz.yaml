# The variable slope of Figs 6-8 with the implicit TSMC at 50 Hz, the rate of a spherical robot
# behind a radio link, with the sample-consistent surface (implicit.sampled_surface;
# docs/implicit-discretization.md). The plant keeps its 1e-4 s RK4 step (200 substeps).
/**:
  ros__parameters:
    controller: tsmc
    discretization: implicit
    implicit.disturbance_prediction: true
    implicit.sampled_surface: true
    control_rate_hz: 50.0
    horizon: 80.0
    plant:
      substeps: 200
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
