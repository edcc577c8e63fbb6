"""PDSR controllers: TSMC with disturbance observer and an SMC baseline.

ROS-free core (``controller_model``, ``tsmc``, ``smc``, ``position_hold``, ``parameters``,
``controllers``) and the ``tsmc_node`` that wraps it.
"""
