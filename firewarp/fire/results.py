"""What a retrieval returns: the planner's sampler, its statistics and its cost."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..planning.samplers import Sampler


@dataclass
class RetrievalStats:
    """What one retrieval found and where its time went (seconds); counts are 0 where not measured."""

    query_primitives: int = 0  # the new problem's primitives (FIRE) or local grids (FLAME)
    retrieved_entries: int = 0  # database entries retrieved, before one component per distinct sample
    gmm_components: int = 0
    matched_primitives: int = 0  # FLAME: local grids with an exact match in the database
    primitives_s: float = 0.0  # projections (and the workspace's local grids and code rows, if not built before)
    embed_s: float = 0.0
    query_s: float = 0.0  # latent search and the GMM's rows (a near query of the goal alone: the embedding too)
    # FIRE with `near`: the local grids near the targets that this call voxelised and coded itself (the
    # workspace had not been built), seconds inside the call that `Retrieval` reports as occupancy (a near
    # query of the goal alone: its projections too, one launch)
    occupancy_s: float = 0.0


@dataclass
class Retrieval:
    """`make_sampler`'s result: the planner's sampler and what it cost.

    `time_s` is the retrieval proper (counted as planning time); `setup_s` (loading and embedding the
    database, once per process) is reported apart, and `occupancy_s` (building the workspace's
    occupancy grid in local grids when the checker had not, and FIRE's occupancy part of each grid)
    too, which `plan_query` adds to the query's time.
    """

    sampler: Sampler
    time_s: float
    stats: RetrievalStats
    setup_s: float = 0.0
    occupancy_s: float = 0.0

    @property
    def fallback_uniform(self) -> bool:
        """Nothing was retrieved: the planner samples uniformly."""
        return self.sampler.is_uniform

    def plan_stats(self) -> dict:
        """The fields a query's `PlanStats` records."""
        return {**asdict(self.stats), "retrieval_s": self.time_s, "setup_s": self.setup_s, "occupancy_s": self.occupancy_s,
                "fallback_uniform": self.fallback_uniform}
