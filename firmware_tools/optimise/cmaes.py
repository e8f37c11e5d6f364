"""CMA-ES (the ``cma`` package) on the same joint space and bounds as the GA.

cma's own bound handling keeps every candidate within the joint limits; its
normal draws come from our seeded generator, so a run is reproducible.
Invalid gaits (score ``-inf``) are ranked last.
"""

from __future__ import annotations

import math
import sys
import warnings
from types import ModuleType

import numpy as np

from firmware_tools.optimise.base import Optimiser, SearchSpace


def _import_cma() -> ModuleType:
    """``import cma`` without matplotlib.

    cma's package ``__init__`` imports its interactive shortcuts (``cma.s``), which import
    ``matplotlib.pyplot``: half a second of every CMA-ES run, for plots this tool never asks
    cma for. matplotlib is hidden for the length of that import only (cma.s then goes
    without its plot shortcuts, as it does where matplotlib is not installed); a
    matplotlib already imported by the process is left alone."""
    if "cma" in sys.modules:
        return sys.modules["cma"]
    hidden = [m for m in ("matplotlib", "matplotlib.pyplot") if m not in sys.modules]
    try:
        for m in hidden:
            sys.modules[m] = None  # type: ignore[assignment]  # import raises ImportError
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cma.s: "Could not import matplotlib.pyplot"
            import cma
    finally:
        for m in hidden:
            if sys.modules.get(m, 0) is None:
                del sys.modules[m]
    return cma


cma = _import_cma()

_INVALID_COST = 1e9  # cma minimises; -inf scores become a large finite cost
COVARIANCES = ("full", "diagonal")


class CMAES(Optimiser):
    name = "cmaes"

    def __init__(self, space: SearchSpace, population: int | None, sigma0: float,
                 rng: np.random.Generator, covariance: str = "full") -> None:
        if covariance not in COVARIANCES:
            raise ValueError(f"covariance must be one of {', '.join(COVARIANCES)}, "
                             f"got {covariance!r}")
        shape = space.start.shape
        self._shape = shape
        lower = np.broadcast_to(space.lower, shape).ravel()
        upper = np.broadcast_to(space.upper, shape).ravel()
        opts = {
            "bounds": [lower.tolist(), upper.tolist()],
            "randn": lambda *size: rng.standard_normal(size),
            "seed": math.nan,  # draws come from ``randn`` above
            "verbose": -9,
            "verb_disp": 0,
            "verb_log": 0,
            "tolfun": 0,
            "tolflatfitness": 10**9,
            "tolfunhist": 0,
            "tolx": 0,
            "tolstagnation": 10**9,
            # diagonal: separable CMA-ES (a diagonal covariance: O(n) per candidate instead
            # of O(n^2), no eigendecomposition), for large searches where cma's own
            # linear algebra costs more than evaluating the candidates.
            "CMA_diagonal": covariance == "diagonal",
        }
        if population is not None:
            if population < 2:
                raise ValueError(f"population must be at least 2, got {population}")
            opts["popsize"] = population
        self.covariance = covariance
        x0 = space.clip(space.start).ravel()
        self.es = cma.CMAEvolutionStrategy(x0, sigma0, opts)
        super().__init__(space, int(self.es.popsize), sigma0, rng)
        self._asked: list[np.ndarray] = []

    @property
    def sigma(self) -> float:
        return float(self.es.sigma)

    def ask(self) -> np.ndarray:
        self._asked = self.es.ask()
        cands = np.array(self._asked).reshape(len(self._asked), *self._shape)
        return self.space.clip(cands)

    def tell(self, candidates: np.ndarray, scores: np.ndarray) -> np.ndarray:
        scores = np.asarray(scores, dtype=float)
        cost = np.where(np.isfinite(scores), -scores, _INVALID_COST)
        self.es.tell(self._asked, cost.tolist())
        self.generation += 1
        return scores

    def stopped(self) -> bool:
        return bool(self.es.stop())
