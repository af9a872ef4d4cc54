"""The grain engine: pure numerics (numpy + numba), no files, no configuration objects.

The state: ``state`` (the structure of arrays and the physical parameters), ``fields``
(how each array and slot is declared, once), ``features``
(the processes a scene compiles in), ``surface_flow`` (``SurfaceFlow``: the bed surface
and the saltation-layer flow over it, with the run's tallies), ``jit`` (the one numba
wrapper and its cache), ``stack`` (fixed-size scratch arrays on a kernel's stack).

The event core of a step's drift, one idea a module: ``geometry`` (periodic separations,
contact times, drift lines), ``cells`` (the periodic cell grid), ``event_queue``
(indexed min-heap of next events), ``prediction`` (each moving grain's next event),
``drift`` (the event loop), ``collisions`` (what a collision does to its grains),
``contacts`` (collision rules, plastic contacts and the frictionless hold test on
velocities and normals), ``enduring`` (slow contacts of touching grains solved
together), ``deposition`` (holding, deposition and release), ``jam`` (the jam rule for
slow groups).

Around it: ``drag`` (sphere drag laws and the stiff-stable velocity update), ``step``
(the step of the grains alone and its loop, for settling), ``shelter`` (wakes and
exposure, and the wakes marked each step), ``layer`` (the saltation-layer fluid),
``surface`` (the bed surface: membership, the grains flagged for a new exposure or hold
range, hold ranges), ``transport`` (the coupled step of bed, grains and flow),
``bed_checks`` (held and unheld grains of a stored bed), ``profile`` (the cycle counter
around each part of a step, for ``make bench``).
"""
