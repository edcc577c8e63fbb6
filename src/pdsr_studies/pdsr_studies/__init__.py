"""pdsr_studies: runs of the PDSR without ROS on the cores of pdsr_sim and pdsr_control: the
offline runner (``offline``), its batch studies (``batch``, whose compiled step loop is
``batch_loop``) and the bag of an offline run (``offline_bag``)."""
