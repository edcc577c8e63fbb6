# variable_slope_implicit (TSMC, implicit, disturbance prediction, 1 kHz) with the sensor
# noise of variable_slope_noisy: theta std 2e-4 rad, theta_dot std 5e-3 rad/s, seed 1.
/**:
  ros__parameters:
    controller: tsmc
    discretization: implicit
    implicit.disturbance_prediction: true
    horizon: 80.0
    sensor:
      seed: 1
      theta_noise_std: 2.0e-4     # [rad]
      theta_dot_noise_std: 5.0e-3 # [rad/s]
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
