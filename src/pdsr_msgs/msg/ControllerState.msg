# Internals of the controller for one PlantState, for plotting and analysis.
# Accelerations are in theta_ddot units [rad/s^2]; torques in [N m].

std_msgs/Header header            # stamp: the stamp of the PlantState it answers
uint64 state_seq                  # seq of the PlantState it answers
string controller                 # "tsmc" or "smc"

float64 equilibrium               # theta_e(alpha) of the controller's model: metrics use theta - equilibrium [rad]
float64 reference                 # desired theta (theta_e, or the position-hold shaped reference) [rad]
float64 reference_dot             # [rad/s]
float64 reference_ddot            # [rad/s^2]
float64 error                     # theta - reference [rad]
float64 error_dot                 # theta_dot - reference_dot [rad/s]

float64 s1                        # TSMC: s1 = error; SMC: error
float64 s2                        # TSMC: s2 (includes the observer's s); SMC: s = error_dot + lambda error
float64 observer_z                # TSMC observer state z [rad/s] (SMC: 0)
float64 observer_s                # TSMC observer sliding variable s = z - theta_dot [rad/s] (SMC: 0)
float64 disturbance_estimate      # estimated compound disturbance D_hat [rad/s^2] (SMC: 0)
float64 drift                     # controller model's f(theta, theta_dot, alpha) [rad/s^2]
float64 input_gain                # controller model's g(theta) [rad/s^2 per N m]
float64 virtual_control           # v_r [rad/s^2] (SMC: the commanded theta_ddot)
bool observer_reset               # true on the sample where the observer was (re)initialised
float64 sample_period             # period the law integrated with [s]: 1/control_rate_hz, or (implicit) from regular stamps
float64 disturbance_prediction    # implicit TSMC: one-step-delayed lumped disturbance estimate d_hat [rad/s^2] (else 0)
bool disturbance_prediction_valid # implicit TSMC with prediction: false where d_hat was set to 0 (first sample,
                                  # after a reset or a missed sample, applied_torque not finite); false for other laws
int32 compensated_delay           # implicit TSMC with delay_compensation: loop delay compensated on this sample [periods] (0: none)
int32 measured_delay              # loop delay measured from PlantState.applied_state_seq [periods]; -1 when not measured
