"""The report's genetic algorithm (SPEC §7, report §5.1).

Rank selection on the score, no crossover, every child mutated every
generation with a Gaussian of scale ``σ_g = σ_0·exp(-g/τ)`` on the joint
coordinates only (never on ``rp``), kept within the joint limits by
reflection. The ``elite`` best individuals carry over unchanged (and are not
re-evaluated), so the best scores never fall: the report's Figure 7 is
increasing and concave.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_tools.optimise.base import Optimiser, SearchSpace


class ReportGA(Optimiser):
    name = "ga"
    DEFAULT_POPULATION = 90

    def __init__(self, space: SearchSpace, population: int, sigma0: float,
                 rng: np.random.Generator, tau: float, elite: int) -> None:
        super().__init__(space, population, sigma0, rng)
        if population < 2:
            raise ValueError(f"population must be at least 2, got {population}")
        if not 0 <= elite < population:
            raise ValueError(f"elite must be in [0, population), got {elite}")
        if tau <= 0:
            raise ValueError(f"tau must be > 0, got {tau}")
        self.tau = tau
        self.elite = elite
        self._pop: np.ndarray | None = None  # current population (N, 4, K, 3)
        self._scores: np.ndarray | None = None
        self._carried: np.ndarray | None = None

    @property
    def sigma(self) -> float:
        return self.sigma0 * math.exp(-self.generation / self.tau)

    def mutate(self, parents: np.ndarray) -> np.ndarray:
        """Every child mutated: Gaussian noise of scale σ_g, reflected into the limits."""
        noise = self.rng.normal(0.0, self.sigma, size=parents.shape)
        return self.space.reflect(parents + noise)

    def rank_weights(self, scores: np.ndarray) -> np.ndarray:
        """Linear ranking: the best has weight N, the worst 1; invalid ones 0."""
        n = scores.shape[0]
        order = np.argsort(-scores, kind="stable")
        w = np.empty(n)
        w[order] = np.arange(n, 0, -1, dtype=float)
        w[~np.isfinite(scores)] = 0.0
        if w.sum() == 0:  # nothing valid yet: select uniformly
            w[:] = 1.0
        return w / w.sum()

    def ask(self) -> np.ndarray:
        if self._pop is None:
            # Generation 0: the starting gait and mutants of it.
            first = self.space.start[None]
            kids = self.mutate(np.repeat(first, self.population - 1, axis=0))
            self._carried = np.empty((0, *first.shape[1:]))
            return np.concatenate([first, kids])
        assert self._scores is not None
        order = np.argsort(-self._scores, kind="stable")
        self._carried = self._pop[order[: self.elite]]
        self._carried_scores = self._scores[order[: self.elite]]
        idx = self.rng.choice(self._pop.shape[0], size=self.population - self.elite,
                              p=self.rank_weights(self._scores))
        return self.mutate(self._pop[idx])

    def tell(self, candidates: np.ndarray, scores: np.ndarray) -> np.ndarray:
        scores = np.asarray(scores, dtype=float)
        if self._pop is None:
            self._pop, self._scores = candidates, scores
        else:
            self._pop = np.concatenate([self._carried, candidates])
            self._scores = np.concatenate([self._carried_scores, scores])
        self.generation += 1
        return self._scores
