"""Samplers handed to the kernel planners as data: uniform, or a GMM mixed with uniform.

FIRE retrieves critical samples and plans with a GMM over them (sigma^2 = 0.2, lambda = 0.5, seed
paper Sec. IV-E); STATIC is the same mixture over every critical sample of the database.
`Experience` says how RRT-Connect uses such a mixture: the paper's way or firewarp's extension.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class Experience(enum.Enum):
    """How RRT-Connect uses the retrieved critical samples (a `Sampler`'s GMM).

    GMM: the paper's sampler: both trees draw from the mixture with probability lambda.
    CONNECT: firewarp's extension, not in the paper: only the goal tree draws from the mixture, whose
    components are the `CONNECT_COMPONENTS` critical samples nearest the goal (joint space; selected
    per query inside the planner's kernel), and it grows on towards each mixture sample
    (RRT-Connect's connect) instead of taking one step; the start tree samples uniformly. On the MBM problems the goal is the constrained end (a shelf, a
    cage) and a tree there spends most of the search on blocked extensions; the critical samples
    near the goal say where its way out lies (the databases are mined with x_target = the goal).
    """

    GMM = "gmm"
    CONNECT = "connect"


# Experience.CONNECT: critical samples nearest the goal kept as components; chosen on generated problems with
# FIRE's near queries: 5-8% faster than 200 on the shelves and Cage, as fast on the easy sets
# (docs/results/connect-components-validation.txt).
CONNECT_COMPONENTS = 100
CONNECT_MIX = 0.8  # Experience.CONNECT: the goal tree's default lambda
# Experience.CONNECT: the default sigma^2 (the paper's GMM: 0.2); chosen on generated problems, not the MBM
# ones: 7-15% faster than 0.2 on the shelves and Cage, as fast on the easy sets (docs/results/connect-sigma2-validation.txt).
CONNECT_SIGMA2 = 0.4
# Experience.CONNECT: the share of the goal tree's mixture samples drawn at twice sigma (the paper's GMM: 0, one
# spread); chosen on generated problems: Tall-Shelf's checks -15% (MBM's -8%), the other sets within 4%, where one
# wider sigma^2 (0.7-1.0) that helps Tall as much costs Thin 30-40% (docs/benchmarks.md).
CONNECT_WIDE = 0.5
# A deferred retrieval that retrieves at once where the goal's hand is enclosed (`SamplerSpec.enclosed`; firewarp's).
# The threshold from the distributions on 40 generated problems per set: shelf bins 95-100% at >= 21 of 26,
# tables 5-7%, box and Cage none (docs/benchmarks.md).
ENCLOSURE_REACH = 0.4  # m: an obstacle this near the goal's hand blocks its direction (`SamplerSpec.enclosed`)
ENCLOSED_DIRECTIONS = 21  # blocked directions of 26 that make a goal enclosed: MBM's shelf bins 21-24, tables, Cage 12-20
# Experience.CONNECT with FIRE: query primitives only from the local grids within this distance (m) of one of
# the goal's projection points (the paper: every grid); chosen on generated problems (docs/results/connect-near-validation.txt).
CONNECT_NEAR = 0.2


def check_mixture(sigma2: float, mix: float, wide: float = 0.0) -> None:
    """A GMM mixed with uniform needs sigma^2 > 0, a probability lambda in [0, 1] and a wide share in [0, 1]."""
    if not sigma2 > 0 or not 0 <= mix <= 1 or not 0 <= wide <= 1:
        raise ValueError(f"need sigma2 > 0, 0 <= mix <= 1 and 0 <= wide <= 1, got sigma2={sigma2}, mix={mix}, "
                         f"wide={wide}")


@dataclass(frozen=True)
class Sampler:
    """`centers` (K, D) empty means uniform sampling; a share `wide` of the mixture samples is drawn at twice
    the standard deviation (firewarp's CONNECT; 0, the paper's GMM: one spread)."""

    centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 8)))
    sigma2: float = 0.2
    mix: float = 0.5
    name: str = "uniform"
    wide: float = 0.0

    @classmethod
    def uniform(cls, dof: int = 8) -> "Sampler":
        return cls(centers=np.zeros((0, dof)), name="uniform")

    @classmethod
    def gmm(cls, centers, sigma2: float = 0.2, mix: float = 0.5, name: str = "gmm", wide: float = 0.0) -> "Sampler":
        centers = np.asarray(centers, np.float64)
        if centers.ndim != 2:
            raise ValueError(f"GMM centres must be a (K, D) array, got shape {centers.shape}")
        check_mixture(sigma2, mix, wide)
        return cls(centers=centers, sigma2=sigma2, mix=mix, name=name, wide=wide)

    @property
    def is_uniform(self) -> bool:
        return len(self.centers) == 0 or self.mix == 0


SAMPLER_KINDS = ("uniform", "fire", "flame", "static", "mpnet")  # SamplerSpec.kind

