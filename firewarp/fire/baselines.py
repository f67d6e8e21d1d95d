"""The FLAME and STATIC baselines (seed paper Sec. V).

FLAME (Chamzas et al. 2021, as KavrakiLab/pyre builds it; `fire.flame`): a database of waypoints,
each tied to the occupied local grids the robot's body touches there (`firewarp mine --flame`);
primitives are the local grids alone, and a new workspace's occupied grid retrieves the database
grids with the same 64-bit occupancy code whose centres are within 0.2 m (pyre's retrieval radius).
Nothing retrieved: uniform sampling. A database of FIRE's Alg. 1 (grids holding the link
projections; what `--sampler flame` read before) is refused.
STATIC (Iversen 2016, Lehner 2017 as emulated in the paper): every critical sample of the database
(a waypoint some entry refers to: one of its projections lies in an occupied local grid), whatever
the problem. Waypoints near no obstacle, such as the tuck start, are stored but are not critical.
"""

from __future__ import annotations

import time

import numpy as np

from ..planning.samplers import Sampler
from .database import FireDatabase
from .flame import FLAME_MATCH_RADIUS, match_offsets, require_flame_database
from .primitives import local_grids
from .results import RetrievalStats


class FlameRetriever:
    """FLAME's retrieval over a FLAME database (`fire.flame`, `firewarp mine --flame`).

    As pyre's Flame::setBiasedSampler: each occupied local grid of the new workspace retrieves the
    database grids with the same 64 voxels whose centres lie within `match_radius` (pyre: nearestR
    0.1 over 0.5 |dt|, i.e. 0.2 m); their waypoints are pooled, one GMM component per distinct
    waypoint when `config.unique` (BiasedStateSampler). Exact and batched: the database's distinct
    grids are sorted by (occupancy code, lattice key) as one int64; a query looks up its grids' codes,
    then the lattice offsets within the radius (`flame.match_offsets`) of the grids whose code the
    database holds. A database built by FIRE's Alg. 1 is refused (one-line DatabaseFormatError).
    """

    def __init__(self, db: FireDatabase, config, match_radius: float = FLAME_MATCH_RADIUS, where: str | None = None):
        require_flame_database(db, where or "the database")
        self.db, self.config, self.match_radius = db, config, float(match_radius)
        self.offsets = match_offsets(db.side, self.match_radius)
        usable = db.retrieval_entries  # (a FLAME database has no mining-only path samples)
        keys = db.entry_key[usable].astype(np.int64)
        codes = db.entry_code[usable].astype(np.uint64)
        self.codes = np.unique(codes)  # distinct occupancy codes, sorted
        # Composite int64 of (code rank, key - lo) over a box 2 reaches beyond the database's grids: a query
        # grid within one reach of them keeps every offset cell inside, so composite(key + d) =
        # composite(key) + delta(d); a grid further out matches nothing.
        reach = int(np.abs(self.offsets).max())
        self._lo = (keys.min(0) if len(keys) else np.zeros(3, np.int64)) - 2 * reach
        self._shape = ((keys.max(0) + 2 * reach + 1 - self._lo) if len(keys) else np.ones(3, np.int64)).astype(np.int64)
        if len(self.codes) * float(np.prod(self._shape.astype(np.float64))) >= 2.0 ** 62:
            raise ValueError("FLAME database: too many distinct codes over too large a lattice for one int64 key")
        self._reach = reach
        self._delta = (self.offsets[:, 0] * self._shape[1] + self.offsets[:, 1]) * self._shape[2] + self.offsets[:, 2]
        composite = self._composite(np.searchsorted(self.codes, codes), keys)
        order = np.lexsort((db.entry_sample[usable], composite))
        composite, rows = composite[order], db.entry_sample[usable][order].astype(np.int64)
        starts = np.flatnonzero(np.r_[True, composite[1:] != composite[:-1]])
        self.grid_composite = composite[starts]  # distinct database grids (code, key), sorted
        self.grid_key, self.grid_code = keys[order][starts], codes[order][starts]
        self.grid_start = np.r_[starts, len(rows)]  # CSR: waypoint rows of grid i: rows[start[i]:start[i+1]]
        self.rows = rows

    @classmethod
    def from_file(cls, path, config) -> "FlameRetriever":
        return cls(FireDatabase.load(path), config, where=str(path))

    def _composite(self, code_rank: np.ndarray, keys: np.ndarray) -> np.ndarray:
        k = np.asarray(keys, np.int64) - self._lo
        sx, sy, sz = (int(v) for v in self._shape)
        return ((np.asarray(code_rank, np.int64) * sx + k[..., 0]) * sy + k[..., 1]) * sz + k[..., 2]

    def matches(self, grids) -> tuple[np.ndarray, np.ndarray]:
        """(query grid rows, database grid rows) of every match: the same code, centres within the radius."""
        none = (np.zeros(0, np.int64), np.zeros(0, np.int64))
        if len(grids) == 0 or len(self.grid_composite) == 0:
            return none
        rank = np.minimum(np.searchsorted(self.codes, grids.codes), len(self.codes) - 1)
        keys = grids.keys.astype(np.int64)
        near = ((keys >= self._lo + self._reach) & (keys < self._lo + self._shape - self._reach)).all(-1)
        query = np.flatnonzero((self.codes[rank] == grids.codes) & near)  # a code the database holds, in reach
        if len(query) == 0:
            return none
        composite = (self._composite(rank[query], keys[query])[:, None] + self._delta[None]).ravel()  # (Q x K)
        pos = np.minimum(np.searchsorted(self.grid_composite, composite), len(self.grid_composite) - 1)
        hit = np.flatnonzero(self.grid_composite[pos] == composite)
        return query[hit // len(self._delta)], pos[hit]

    def retrieve(self, checker, start, goal) -> tuple[np.ndarray, RetrievalStats]:
        t0 = time.perf_counter()
        grids = local_grids(checker.packed_occupancy)  # kept for the workspace's next query
        t1 = time.perf_counter()
        query, found = self.matches(grids)
        retrieved = int((self.grid_start[found + 1] - self.grid_start[found]).sum())
        pick = _distinct(found, len(self.grid_composite)) if self.config.unique else found
        n = self.grid_start[pick + 1] - self.grid_start[pick]
        index = np.repeat(self.grid_start[pick] - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
        rows = self.rows[index]
        if self.config.unique:
            rows = _distinct(rows, len(self.db.samples))
        stats = RetrievalStats(query_primitives=len(grids), matched_primitives=len(_distinct(query, len(grids))),
                               retrieved_entries=retrieved, gmm_components=int(len(rows)), primitives_s=t1 - t0,
                               query_s=time.perf_counter() - t1)
        return self.db.samples[rows], stats


def _distinct(values: np.ndarray, size: int) -> np.ndarray:
    """np.unique of indices in [0, size), by a mask (faster than sorting for tens of thousands)."""
    mask = np.zeros(size, bool)
    mask[values] = True
    return np.flatnonzero(mask)


class StaticRetriever:
    def __init__(self, db: FireDatabase, config):
        self.db, self.config = db, config
        rows = db.entry_sample[db.retrieval_entries].astype(np.int64)
        self.rows = np.unique(rows) if config.unique else rows
        self.samples = db.samples[self.rows]  # the same for every query (read-only)
        self.samples.flags.writeable = False
        self._fixed: dict = {}  # `fixed_sampler`'s, by (sigma^2, lambda, name)

    def retrieve(self, checker, start, goal) -> tuple[np.ndarray, RetrievalStats]:
        return self.samples, RetrievalStats(retrieved_entries=int(len(self.rows)), gmm_components=int(len(self.rows)))

    def fixed_sampler(self, sigma2: float, mix: float, name: str, wide: float = 0.0) -> tuple[Sampler, RetrievalStats]:
        """`retrieve`'s mixture as a sampler, the same for every query: made once per sigma^2, lambda, name and
        wide share (a deferred query's interim sampler; read-only, as its stats)."""
        key = (float(sigma2), float(mix), name, float(wide))
        kept = self._fixed.get(key)
        if kept is None:
            samples, stats = self.retrieve(None, None, None)
            kept = self._fixed[key] = (Sampler.gmm(samples, sigma2=sigma2, mix=mix, name=name, wide=wide) if len(samples)
                                       else Sampler.uniform(self.db.dof), stats)
        return kept
