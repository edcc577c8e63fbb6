# State of the pendulum-driven spherical robot on the inclined plane.
# One sample per control period. SI units, angles in radians (REP 103).
# Sign conventions (see docs/driver-contract.md): the plane axis i points
# uphill; phi > 0 rolls the shell uphill; theta is the pendulum angle from the
# plane normal, so the pendulum's angle from the vertical is alpha + theta.

std_msgs/Header header      # stamp: simulation (or measurement) time of the sample
uint64 seq                  # sample counter: 0 for the first sample, +1 per control period

float64 theta               # pendulum angle from the plane normal [rad]
float64 theta_dot           # [rad/s]
float64 alpha               # slope of the plane [rad], > 0 when i points uphill
float64 alpha_dot           # [rad/s]
float64 alpha_ddot          # [rad/s^2]
float64 phi                 # shell rotation relative to the plane [rad], > 0 rolls uphill
float64 phi_dot             # [rad/s]
float64 x                   # position along the plane, x = x0 + rho * phi [m]
float64 applied_torque      # motor torque really applied over the period that ended at this sample,
                            # after the actuator's own limits and safety logic [N m]
int64 applied_state_seq -1  # state_seq of the command whose torque was applied over the period that
                            # ended at this sample; -1 when the safe torque or no command was applied
                            # (or the driver cannot tell)
