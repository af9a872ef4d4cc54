"""The figures of bedsim, drawn with matplotlib, the ``bedsim[plot]`` extra.

Modules: ``figures`` (transport against the laws, sensitivities, time series, trajectories),
``bed_frames`` (the grains of a bed file or of a run's snapshots, read for a picture,
a film or a VTK export) and ``bed_figure`` (the plan view of the paper's figure 8 and
the animation of a run).
"""
