# The SMC baseline of Figs 11-13 with -K sign(s) discretized implicitly (its projection,
# -K sat(s / (Ts K))); it estimates no disturbance, by design. 1 kHz.
/**:
  ros__parameters:
    controller: smc
    discretization: implicit
    horizon: 80.0
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
