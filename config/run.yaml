# Run-wide parameters (pdsr_common.run_parameters): every node of a run reads the same value.
/**:
  ros__parameters:
    control_rate_hz: 1000.0    # [Hz] one PlantState per period; k * Ts >= 2 is unstable
                               # (docs/model-notes.md#sampled-loop)
    horizon: 80.0              # [s] the plant stops by itself here
    mode: lockstep             # lockstep | realtime
    min_subscribers: 1         # plant_state subscribers the plant waits for before step 0
