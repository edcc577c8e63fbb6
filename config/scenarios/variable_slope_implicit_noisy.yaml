# variable_slope_implicit (TSMC, implicit, disturbance prediction, 1 kHz) with the sensor
# noise of variable_slope_noisy: theta std 2e-4 rad, theta_dot std 5e-3 rad/s, seed 1.
# The law uses a model-based velocity estimate (20 Hz toward the measurement) and a low-pass
# disturbance estimate (5 Hz: f_v / 4, the critically damped pair of estimator poles); the
# sweep behind the choice is in docs/paper-reproduction.md, the derivation in
# docs/implicit-discretization.md ("Measurement noise").
/**:
  ros__parameters:
    controller: tsmc
    discretization: implicit
    implicit.disturbance_prediction: true
    implicit.velocity_filter_hz: 20.0     # [Hz]
    implicit.disturbance_filter_hz: 5.0   # [Hz]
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
