# bag_recorder (pdsr_bag): record every topic of the graph into a rosbag2 v9 MCAP bag.
# Layered after robot/plant/slope/tsmc (docs/architecture.md); nodes ignore keys they do not
# declare. The recorder also stores every parameter it was given (the whole layered config)
# in the bag's custom_data "pdsr_bag.parameters", so pdsr_plot finds e.g. the torque limits.
/**:
  ros__parameters:
    bag:
      path: ""                 # output directory; "" -> rosbag2_YYYY_MM_DD-HH_MM_SS in the cwd
                               # (an existing path is refused)
      topics: ""               # comma/space separated; "" -> every topic (like ros2 bag record -a)
      compression: none        # MCAP chunk compression: none | zstd
      discovery_period: 0.2    # [s] search for new topics
      flush_period: 0.5        # [s] chunk flush to disk, <= 1 s: a SIGKILL loses at most this
      queue_depth: 10000       # history depth of the recorder's (reliable) subscriptions
      include_hidden: false    # also record hidden topics (a name part starting with _)
      regex: ""                # record only topics this regular expression finds a match in
                               # (ros2 bag record -e); with topics: those and the matches
      exclude_regex: ""        # ... minus the topics this one finds a match in
      max_bag_size: 0          # [B] split into NAME_0.mcap, NAME_1.mcap, ... at this size (-b)
      max_bag_duration: 0.0    # [s] ... or at the first message more than this after the
                               # file's first (-d); 0: one file
      paused: false            # record nothing while true (--start-paused); settable at run time
