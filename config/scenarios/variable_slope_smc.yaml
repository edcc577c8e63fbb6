# Paper Figs 11-13: the variable slope of Figs 6-8 with the plain SMC baseline
# (s = e_dot + lambda e, lambda = 10, K = 10), same disturbance and saturation.
/**:
  ros__parameters:
    controller: smc
    horizon: 80.0
    profile:
      type: sine
      offset: 0.39269908169872414
      amplitude: 0.2617993877991494
      angular_frequency: 0.07853981633974483
      phase: 0.0
