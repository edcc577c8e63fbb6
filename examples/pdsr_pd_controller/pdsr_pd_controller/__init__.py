"""PD controller with gravity compensation: a worked example of a pdsr controller plug-in."""
