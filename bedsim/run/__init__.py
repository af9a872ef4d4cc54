"""Running a scene over a stored bed, split as Oceananigans splits a run: the model
(`scene`: the engine state of one scene, which advances by whole time steps) and the
`simulation` around it (the clock, output intervals, callbacks, scheduled writers).
Around those: `diagnostics` (phi, the momentum budget and the counts of an interval,
computed only here), `writers` (run.nc, trajectories.nc, snapshots.nc), `callbacks`
(instability, interrupts, progress, checkpoints), `checkpoint` (the checkpoint file),
`settle_checkpoint` (a settle's checkpoint, the same file's other use),
`summary` (the finished run's figures), `bedsource` (the bed: loaded, or settled and
stored) and `folder` (``bedsim run``: the run folder's refusals, lock and resume)."""

DEFAULT_CHECKPOINT_EVERY = 60.0
"""Wall seconds (s) between the checkpoints of a run or a settle, unless told (here, so
that the command line reads it without loading the engine)."""
