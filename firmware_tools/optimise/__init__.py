"""Offline gait optimisers over joint-space gait tables (SPEC §7 and beyond).

Every optimiser has the same ask / tell shape over waypoint arrays
``(n, leg, waypoint, joint)``; :func:`~firmware_tools.optimise.driver.optimise`
runs any of them against the batched evaluator with one budget semantics
(evaluations counted the same way), so a new optimiser is one module here.
"""

from firmware_tools.optimise.base import OPTIMISERS, Optimiser, make_optimiser
from firmware_tools.optimise.driver import OptimiseResult, optimise

__all__ = ["OPTIMISERS", "OptimiseResult", "Optimiser", "make_optimiser", "optimise"]
