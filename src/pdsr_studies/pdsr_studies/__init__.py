"""pdsr_studies: runs of the PDSR without ROS on the cores of pdsr_sim and pdsr_control and
their analysis: the offline runner (``offline``), its batch studies (``batch``, whose compiled
step loop is ``batch_loop``), the bag of an offline run (``offline_bag``), the metrics
(``metrics``: the one definition of every metric) and ``pdsr_plot`` (``plot``, ``study_plot``,
``animation``: figures and metrics of bags and studies)."""
