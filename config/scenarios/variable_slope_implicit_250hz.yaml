# variable_slope_implicit at 250 Hz: the rate where the explicit TSMC is unstable (k Ts = 4).
# The plant keeps its 1e-4 s RK4 step (40 substeps per period).
/**:
  ros__parameters:
    controller: tsmc
    discretization: implicit
    implicit.disturbance_prediction: true
    control_rate_hz: 250.0
    horizon: 80.0
    plant:
      substeps: 40
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
