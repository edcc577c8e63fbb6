"""Record every topic to rosbag2 MCAP bags, replay them, plot and measure runs offline."""
