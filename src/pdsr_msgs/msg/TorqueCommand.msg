# Motor torque command answering one PlantState.

std_msgs/Header header      # stamp: the stamp of the PlantState it answers
uint64 state_seq            # seq of the PlantState it answers
float64 torque              # command after the controller's own output saturation [N m]
float64 torque_unsaturated  # the control law's output before that saturation [N m]
