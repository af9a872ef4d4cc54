"""``bedsim check physics``: grain-scale behaviour beside published relations (level 2).

The paper's §4 calls these the level-2 validation: the physical plausibility of single
grains, beside the level-1 comparison of phi with the transport laws (figure 10). Three
checks, each a module; every row names its reference (``references``), and the
full account, with the measured table, is docs/physics-checks.md:

- ``settling``: single grains of 2, 4 and 8 mm settling in still water against the drag
  law's terminal velocity, the exact fall and Ferguson & Church (2004);
- ``saltation``: a 4 mm grain hopping at U_s = 0.8 m/s (figure 9) against the paper's
  saltation velocity and Sklar & Dietrich's (2004) hop length and height;
- ``transport``: the moving grains' velocity and areal number density against tau*
  over transport runs, set beside Sklar & Dietrich (2004) and Lajeunesse et al. (2010)
  as a report.

Each check is a function giving ``rows.Comparison`` rows; CHECKS maps the names the
command takes to them (each called with its default size). ``scenes`` builds the beds
and single-grain scenes they stand on, in memory.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from bedsim.physics_checks.rows import Comparison

__all__ = ["CHECKS", "Comparison"]


def _settling() -> list[Comparison]:
    from bedsim.physics_checks.settling import settling_rows

    return settling_rows()


def _saltation() -> list[Comparison]:
    from bedsim.physics_checks.saltation import saltation_rows

    return saltation_rows()


def _transport() -> Iterable[Comparison]:
    from bedsim.physics_checks.transport import transport_rows

    return transport_rows()


CHECKS: dict[str, Callable[[], Iterable[Comparison]]] = {
    "settling": _settling,
    "saltation": _saltation,
    "transport": _transport,
}
"""The checks by the name ``--check`` takes, in the order the command runs them."""
