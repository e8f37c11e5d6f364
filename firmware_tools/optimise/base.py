"""The optimiser interface, and the bounds every optimiser keeps (joint limits)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SearchSpace:
    """Joint coordinates of the waypoints, within the joint limits; ``rp`` is never searched."""

    start: np.ndarray  # (4, K, 3)
    lower: np.ndarray  # broadcastable to start: the joint limits
    upper: np.ndarray

    def clip(self, w: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(w, self.lower), self.upper)

    def reflect(self, w: np.ndarray) -> np.ndarray:
        """Fold values that stepped past a limit back inside (then clip what is still out)."""
        w = np.where(w > self.upper, 2 * self.upper - w, w)
        w = np.where(w < self.lower, 2 * self.lower - w, w)
        return self.clip(w)


class Optimiser(ABC):
    """Ask for candidates, tell their scores (higher is better, ``-inf`` = invalid)."""

    name: str = ""

    def __init__(self, space: SearchSpace, population: int, sigma0: float,
                 rng: np.random.Generator) -> None:
        self.space = space
        self.population = population
        self.sigma0 = sigma0
        self.rng = rng
        self.generation = 0

    @abstractmethod
    def ask(self) -> np.ndarray:
        """Candidates to evaluate this generation, (n, 4, K, 3)."""

    @abstractmethod
    def tell(self, candidates: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """Take the scores of the last :meth:`ask`; return the scores of this generation's
        whole population (evaluated or carried over), for the history."""

    @property
    def sigma(self) -> float:
        """The current mutation / step scale (radians)."""
        return self.sigma0

    def stopped(self) -> bool:
        """True when the optimiser has nothing left to try."""
        return False


OPTIMISERS = ("ga", "cmaes")


def make_optimiser(name: str, space: SearchSpace, population: int | None, sigma0: float,
                   seed: int, tau: float, elite: int) -> Optimiser:
    """Build optimiser ``name`` (``ga`` or ``cmaes``) seeded with ``seed``."""
    rng = np.random.default_rng(seed)
    if name == "ga":
        from firmware_tools.optimise.ga import ReportGA

        return ReportGA(space, population or ReportGA.DEFAULT_POPULATION, sigma0, rng, tau, elite)
    if name == "cmaes":
        from firmware_tools.optimise.cmaes import CMAES

        return CMAES(space, population, sigma0, rng)
    raise ValueError(f"unknown optimiser {name!r} (expected one of {', '.join(OPTIMISERS)})")
