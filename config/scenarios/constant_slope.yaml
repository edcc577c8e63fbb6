# Paper Figs 3-5: constant slope alpha = pi/8, TSMC, saturation [-1, 1.5] N m, paper disturbance.
/**:
  ros__parameters:
    controller: tsmc
    horizon: 80.0
    profile:
      type: constant
      offset: 0.39269908169872414   # pi/8 [rad]
