"""The settled bed: building it, storing and loading it, and what it is made of.

Modules: ``settle`` (settling a bed from its spec, batch by batch, in the grain
engine), ``arrays`` (``BedArrays``: the arrays that describe a settled bed, on disk and
in memory), ``store`` (the netCDF-4 bed file: writing, reading, checking), and
``diagnostics`` (depth, bulk solid fraction, overlaps, support equilibrium).
"""
