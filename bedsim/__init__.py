"""bedsim: a discrete-particle simulator of bedload sediment transport.

Implements the model of Heald, McEwan & Tait (2004), Phil. Trans. R. Soc. Lond. A 362,
1973-1986: smooth spheres on a settled periodic bed, moved by a unidirectional flow.

Packages: ``config`` (the TOML specs and their models), ``bed`` (settling and the bed
file), ``engine`` (the compiled physics: pure numerics, no files), ``run`` (one scene
and the Simulation around it: clock, outputs, checkpoints), ``output`` (the registry of
stored variables and the CF time-series writer), ``sweep`` (the tau* series: expand,
execute, collect), ``report`` (the series' threshold, slopes and ratios to the laws),
``plot`` (figures), ``physics_checks`` and ``numerical_checks`` (``bedsim check physics``,
``bedsim check stability``, ``bedsim converge``).

Modules: ``cli`` with ``cli_support``, ``cli_plot`` and ``cli_pictures`` (the commands),
``laws`` (the empirical transport laws), ``datasets`` (``open_run``, ``open_series`` for
notebooks), ``stats`` (equilibrium start, batch means, standard errors), ``codes``
(grain-state and support codes, gravity: shared by bed and engine), ``errors`` and
``write_errors`` (one-line errors), ``atomic`` (files written whole or not at all),
``interrupt`` (SIGINT and SIGTERM that keep the work), ``locks`` (locks on beds and run
folders), ``left_out`` (figures left out with a reason), ``pause`` (test-only pause
points), ``progress`` (progress bars), ``provenance`` (the source and history of written
files), ``textformat`` (values written briefly), ``vtk_export`` (ParaView files),
``digests`` (six short runs' digests, to show an engine change moved nothing), and the
benchmarks of ``make bench``: ``bench``, ``bench_contacts``, ``bench_transport``,
``bench_profile``, ``bench_yade`` (and ``bench_scaling``, docs/scaling.md; ``bench_ab``,
this engine against another commit's, in turns).
"""

import os

# numba vectorises math with Intel SVML when it finds the library; its results differ
# in the last bit from the C library's, which settling amplifies into another bed
os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")

__version__ = "0.1.0"

__all__ = ["open_run", "open_series", "__version__"]


def __getattr__(name: str):
    """``bedsim.open_run`` and ``bedsim.open_series`` (see `bedsim.datasets`), imported
    on first use so that ``import bedsim`` stays light."""
    if name in ("open_run", "open_series"):
        from bedsim import datasets

        return getattr(datasets, name)
    raise AttributeError(f"module 'bedsim' has no attribute {name!r}")
