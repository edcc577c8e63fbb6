# Beyond the paper: the variable slope of Figs 6-8 with the position-hold outer loop, so the
# robot stops on the slope instead of rolling away (docs/model-notes.md#standing-still).
/**:
  ros__parameters:
    controller: tsmc
    horizon: 80.0
    profile:
      type: sine
      offset: 0.39269908169872414
      amplitude: 0.2617993877991494
      angular_frequency: 0.07853981633974483
      phase: 0.0
    position_hold.enabled: true
