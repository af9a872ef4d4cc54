"""The grain engine: pure numerics (numpy + numba), no files, no configuration objects.

Modules: ``drag`` (sphere drag laws and the stiff-stable velocity update), ``contacts``
(collision rules, plastic contacts, the frictionless hold test), ``cells`` (the periodic
cell grid), ``event_queue`` (indexed min-heap of next events), ``state`` (the structure
of arrays), ``geometry`` (periodic separations, contact times, drift lines), ``drift``
(time-ordered collision events inside a step), ``resting`` (grains at rest: enduring
contacts solved together, deposition, release, the jam rule), ``step`` (one
kick-drift-kick step and the advance loop).
"""
