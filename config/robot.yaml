# Physical parameters of the PDSR and its actuator (pdsr_sim.robot_parameters).
# Reference set of docs/model-notes.md (the paper gives none): M = 2 kg, r_G = 0.068 m,
# climb limit asin(r_G / rho) = 42.8 deg. SI units.
/**:
  ros__parameters:
    robot:
      shell_mass: 0.3          # m_s [kg]
      pendulum_mass: 1.7       # m_p [kg]
      shell_radius: 0.1        # rho [m]
      pendulum_length: 0.08    # r [m], must be < rho
      shell_inertia: 0.002     # I_A about the shell centre [kg m^2] = (2/3) m_s rho^2
      initial_position: 1.0    # x0 [m]; x = x0 + rho * phi
      gravity: 9.81            # g [m/s^2]
    actuator:
      torque_min: -1.0         # [N m] lower motor limit (paper)
      torque_max: 1.5          # [N m] upper motor limit (paper)
