"""pdsr_viz: the live view (Foxglove WebSocket) of a pdsr graph or a bag."""
