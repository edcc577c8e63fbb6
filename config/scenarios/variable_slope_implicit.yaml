# The variable slope of Figs 6-8 (TSMC, saturation, paper disturbance) with the TSMC and its
# observer discretized implicitly (backward Euler of the sliding-mode terms, with the
# one-step-delayed disturbance prediction; docs/implicit-discretization.md), 1 kHz.
/**:
  ros__parameters:
    controller: tsmc
    discretization: implicit
    implicit.disturbance_prediction: true
    horizon: 80.0
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
