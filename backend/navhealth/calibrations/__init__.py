"""Calibration of F_S tolerances as a job on the workers: one per (organisation, model
fingerprint, flight profile), queued when a flight is analysed without a calibration for its
model and profile or when a unit's model is adopted; the job runs
:func:`navhealth.diagnostics.on_demand.calibrate_and_cache`, the function the CLI runs."""
