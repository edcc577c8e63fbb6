# Slope of the inclined plane and its time derivatives at header.stamp.
# SI units, angles in radians.

std_msgs/Header header      # stamp: time the sample refers to (simulation time in lockstep)
float64 alpha               # slope [rad]
float64 alpha_dot           # [rad/s]
float64 alpha_ddot          # [rad/s^2]
