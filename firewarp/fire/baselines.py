"""The FLAME and STATIC baselines over a FIRE database (seed paper Sec. V).

FLAME (Chamzas et al. 2021): primitives are the local grids lw alone; two are similar iff they have
the same position and the same 64-bit occupancy code, so retrieval is a hash lookup of every
non-empty grid of the new workspace. Nothing retrieved: uniform sampling.
STATIC (Iversen 2016, Lehner 2017 as emulated in the paper): every critical sample of the database
(a waypoint some entry refers to: one of its projections lies in an occupied local grid), whatever
the problem. Waypoints near no obstacle, such as the tuck start, are stored but are not critical.
"""

from __future__ import annotations

import time

import numpy as np

from .database import FireDatabase
from .primitives import local_grids
from .results import RetrievalStats


class FlameRetriever:
    def __init__(self, db: FireDatabase, config):
        self.db, self.config = db, config
        table: dict[tuple, list[int]] = {}
        usable = db.retrieval_entries  # not the mining-only path samples
        for e, k, c in zip(usable.tolist(), db.entry_key[usable].tolist(), db.entry_code[usable].tolist()):
            table.setdefault((k[0], k[1], k[2], c), []).append(int(db.entry_sample[e]))
        self.table = {key: np.unique(rows) for key, rows in table.items()}

    def retrieve(self, checker, start, goal) -> tuple[np.ndarray, RetrievalStats]:
        t0 = time.perf_counter()
        grids = local_grids(checker.packed_occupancy)  # kept for the workspace's next query
        t1 = time.perf_counter()
        found = [self.table.get((k[0], k[1], k[2], c)) for k, c in zip(grids.keys.tolist(), grids.codes.tolist())]
        found = [f for f in found if f is not None]
        rows = np.concatenate(found) if found else np.zeros(0, np.int64)
        retrieved = len(rows)
        if self.config.unique:
            rows = np.unique(rows)
        stats = RetrievalStats(query_primitives=len(grids), matched_primitives=len(found), retrieved_entries=retrieved,
                               gmm_components=int(len(rows)), primitives_s=t1 - t0, query_s=time.perf_counter() - t1)
        return self.db.samples[rows], stats


class StaticRetriever:
    def __init__(self, db: FireDatabase, config):
        self.db, self.config = db, config
        rows = db.entry_sample[db.retrieval_entries].astype(np.int64)
        self.rows = np.unique(rows) if config.unique else rows

    def retrieve(self, checker, start, goal) -> tuple[np.ndarray, RetrievalStats]:
        return self.db.samples[self.rows], RetrievalStats(retrieved_entries=int(len(self.rows)),
                                                          gmm_components=int(len(self.rows)))
