"""Bring-up of the pdsr graph: the component container (several nodes in one process)."""
