"""pdsr_sim: the ROS-free plant core of the PDSR (robot parameters, model, slope profiles,
disturbances, simulator, config files) and its thin ROS 2 nodes (``*_node.py``)."""
