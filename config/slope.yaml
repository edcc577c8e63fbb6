# Slope profile of the plane (pdsr_sim.slope_profiles.SlopeProfileConfig).
# Paper default: alpha(t) = pi/8 + pi/12 sin(pi t / 40) [rad].
/**:
  ros__parameters:
    profile:
      type: sine                          # constant | sine | step | ramp | piecewise
      offset: 0.39269908169872414         # [rad] constant / sine offset / step and ramp start
      amplitude: 0.2617993877991494       # [rad] sine amplitude / step height
      angular_frequency: 0.07853981633974483  # [rad/s]
      phase: 0.0                          # [rad]
      step_time: 1.0                      # [s]
      ramp_rate: 0.01                     # [rad/s]
      ramp_start: 0.0                     # [s]
      ramp_end: 20.0                      # [s]
      file: ""                            # CSV 't, alpha' rows for piecewise
    slope:
      realtime_rate_hz: 100.0             # [Hz] slope_scheduler_node in realtime mode
