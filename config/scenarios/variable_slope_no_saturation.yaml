# Paper Figs 9-10: the variable slope of Figs 6-8 without input saturation. "Without" is
# modelled as limits far beyond anything the law commands (1e6 N m) on both the motor and the
# controller's output, so nothing is clipped while the values stay finite.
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
    actuator:
      torque_min: -1.0e+6
      torque_max: 1.0e+6
    output.torque_min: -1.0e+6
    output.torque_max: 1.0e+6
