"""Infrastructure shared by the pdsr nodes (and by a robot driver replacing the simulator).

``parameter_spec`` (ROS-free parameter specifications), ``ros_parameters`` (their ROS
declaration), ``qos`` (the stream QoS), ``spinning`` (the spin loop), ``rclpy_compat`` (the one
module that touches rclpy's private names), ``node_main`` (a node's ``main()``: one exit-code
policy) and ``diagnostics`` (one ``/diagnostics`` status). It depends on
neither pdsr_control nor pdsr_sim.
"""
