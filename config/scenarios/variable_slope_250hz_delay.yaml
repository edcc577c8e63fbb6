# variable_slope_implicit_250hz with 12 ms (3 periods) of loop delay in the plant's link model:
# each command acts from the third period after its state. The implicit TSMC with the
# sample-consistent surface measures the delay from PlantState.applied_state_seq and
# compensates it by predicting the state (docs/delay-compensation.md).
/**:
  ros__parameters:
    controller: tsmc
    discretization: implicit
    implicit.disturbance_prediction: true
    implicit.sampled_surface: true
    delay_compensation.periods: -1
    control_rate_hz: 250.0
    horizon: 80.0
    plant:
      substeps: 40
    link:
      command_delay: 0.012
    profile:
      type: sine
      offset: 0.39269908169872414       # pi/8 [rad]
      amplitude: 0.2617993877991494     # pi/12 [rad]
      angular_frequency: 0.07853981633974483  # pi/40 [rad/s]
      phase: 0.0
