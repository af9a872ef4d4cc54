"""Checks of the numerics, beside ``physics_checks`` (the physics against published
relations).

Modules: ``convergence`` (``bedsim converge``: the error of single-grain and transport
figures against the time step and the run length, and their observed orders) and
``stability`` (``bedsim check stability``: the stiff and extreme scenes, each checked
by the energy audit, the overlaps and the budgets).
"""
