# Paper Figs 6-8: alpha(t) = pi/8 + pi/12 sin(pi t / 40), TSMC, saturation [-1, 1.5] N m,
# paper disturbance d(t) = 3 + 2 sqrt(2) sin(sqrt(3) t / 2 + pi / 6). The main scenario.
/**:
  ros__parameters:
    controller: tsmc
    horizon: 80.0
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
