# Beyond the paper: the variable slope of Figs 6-8 with the controller's model 20 % off the
# plant's (every mass, length and inertia of config/robot.yaml times 1.2; the plant unchanged).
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
    model.shell_mass: 0.36          # 0.3 * 1.2 [kg]
    model.pendulum_mass: 2.04       # 1.7 * 1.2 [kg]
    model.shell_radius: 0.12        # 0.10 * 1.2 [m]
    model.pendulum_length: 0.096    # 0.08 * 1.2 [m]
    model.shell_inertia: 0.0024     # 0.002 * 1.2 [kg m^2]
