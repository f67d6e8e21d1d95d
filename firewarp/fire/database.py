"""FIRE's experience database: local primitives -> critical samples, plus the mined training pairs.

One `.npz` file (format `firewarp-fire-db`, versioned, written atomically) holding

- problems: id, scene file, x_target (TARGET's choice), whether x_target is the goal;
- samples: the critical samples (waypoints of the shortcut training paths), their problem and index,
  and mining-only path samples between them (`sample_critical` False; `mining.path_samples`): their
  entries feed pair mining and training, never retrieval (`retrieval_entries`);
- entries: <l : x_prev, x, x_next> (Alg. 1): problem, local-grid lattice key and 64-bit occupancy code,
  projection index, x_proj, and the sample rows of x_prev, x, x_next;
- pairs: similar (Alg. 2) and dissimilar entry-index pairs, and the problems they were mined from.

Entries are appended, never reordered, so pairs stay valid when experiences are added (`mine
--append`).
"""

from __future__ import annotations

import json
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..jsonl import atomic_write

FORMAT = "firewarp-fire-db"
VERSION = 2  # 2: sample_critical (a version-1 reader would retrieve mining-only path samples)


class DatabaseFormatError(ValueError):
    """A file that is not a (supported) FIRE database."""


_ARRAYS = {
    # name: dtype (the shapes: `empty` in __post_init__)
    "problem_ids": np.int64, "problem_target": np.float64, "problem_target_is_goal": np.bool_,
    "samples": np.float64, "sample_problem": np.int32, "sample_waypoint": np.int32, "sample_critical": np.bool_,
    "entry_problem": np.int32, "entry_key": np.int32, "entry_code": np.uint64, "entry_proj": np.int16,
    "entry_x_proj": np.float32, "entry_sample": np.int32, "entry_prev": np.int32, "entry_next": np.int32,
    "similar": np.int32, "dissimilar": np.int32, "pair_problems": np.int32,
}


@dataclass
class FireDatabase:
    dof: int
    num_projections: int
    side: float  # local grid side (m)
    problem_ids: np.ndarray = None
    problem_sources: list = field(default_factory=list)  # scene file of each problem
    problem_target: np.ndarray = None  # (Np, D)
    problem_target_is_goal: np.ndarray = None  # (Np,)
    samples: np.ndarray = None  # (S, D)
    sample_problem: np.ndarray = None
    sample_waypoint: np.ndarray = None
    sample_critical: np.ndarray = None  # (S,) False: a mining-only path sample (default: all critical)
    entry_problem: np.ndarray = None  # (E,)
    entry_key: np.ndarray = None  # (E, 3) lattice key of the local grid
    entry_code: np.ndarray = None  # (E,) uint64 occupancy bits
    entry_proj: np.ndarray = None  # (E,) projection index p
    entry_x_proj: np.ndarray = None  # (E, P)
    entry_sample: np.ndarray = None  # (E,) sample row of x
    entry_prev: np.ndarray = None  # (E,) sample row of PREV(x)
    entry_next: np.ndarray = None  # (E,) sample row of NEXT(x)
    similar: np.ndarray = None  # (Ns, 2) entry pairs
    dissimilar: np.ndarray = None  # (Nd, 2)
    pair_problems: np.ndarray = None  # problem rows whose entries the pairs were mined from
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        d, p = self.dof, self.num_projections
        empty = {"problem_target": (0, d), "samples": (0, d), "entry_key": (0, 3), "entry_x_proj": (0, p),
                 "similar": (0, 2), "dissimilar": (0, 2)}
        for name, dtype in _ARRAYS.items():
            value = getattr(self, name)
            if value is None:
                value = np.ones(len(self.samples), dtype) if name == "sample_critical" and self.samples is not None \
                    else np.zeros(empty.get(name, (0,)), dtype)
            setattr(self, name, np.asarray(value, dtype))
        self.problem_sources = [str(s) for s in self.problem_sources]

    # ------------------------------------------------------------------ views
    @property
    def num_problems(self) -> int:
        return len(self.problem_ids)

    @property
    def num_entries(self) -> int:
        return len(self.entry_problem)

    @property
    def entry_center(self) -> np.ndarray:
        """(E, 3) local grid centres v."""
        return (self.entry_key.astype(np.float64) + 0.5) * self.side

    @property
    def retrieval_entries(self) -> np.ndarray:
        """Rows of the entries retrieval uses: those of critical samples (not mining-only ones)."""
        return np.flatnonzero(self.sample_critical[self.entry_sample])

    @property
    def entry_target(self) -> np.ndarray:
        return self.problem_target[self.entry_problem]

    def entry_features(self, rows=None) -> np.ndarray:
        from .primitives import primitive_features

        rows = slice(None) if rows is None else rows
        return primitive_features(self.entry_code[rows], self.entry_center[rows], self.entry_target[rows],
                                  self.entry_x_proj[rows])

    def problem_row(self, source: str, problem_id: int) -> int | None:
        for row, (s, i) in enumerate(zip(self.problem_sources, self.problem_ids)):
            if s == str(source) and int(i) == int(problem_id):
                return row
        return None

    # ------------------------------------------------------------------ building
    def add_problem(self, problem_id: int, source: str, target: np.ndarray, target_is_goal: bool,
                    samples: np.ndarray, entries: dict, critical: np.ndarray | None = None) -> int:
        """Append one problem's samples and entries; entry sample rows are local to `samples`;
        `critical` (default all True) marks the critical samples among them."""
        row = self.num_problems
        base = len(self.samples)
        self.problem_ids = np.r_[self.problem_ids, np.int64(problem_id)]
        self.problem_sources.append(str(source))
        self.problem_target = np.concatenate([self.problem_target, np.asarray(target, np.float64)[None]])
        self.problem_target_is_goal = np.r_[self.problem_target_is_goal, bool(target_is_goal)]
        samples = np.asarray(samples, np.float64).reshape(-1, self.dof)
        self.samples = np.concatenate([self.samples, samples])
        self.sample_problem = np.r_[self.sample_problem, np.full(len(samples), row, np.int32)]
        self.sample_waypoint = np.r_[self.sample_waypoint, np.arange(len(samples), dtype=np.int32)]
        critical = np.ones(len(samples), bool) if critical is None else np.asarray(critical, bool).reshape(-1)
        if len(critical) != len(samples):
            raise ValueError(f"{len(critical)} critical flags for {len(samples)} samples")
        self.sample_critical = np.r_[self.sample_critical, critical]
        n = len(entries["proj"])
        self.entry_problem = np.r_[self.entry_problem, np.full(n, row, np.int32)]
        self.entry_key = np.concatenate([self.entry_key, np.asarray(entries["key"], np.int32).reshape(n, 3)])
        self.entry_code = np.r_[self.entry_code, np.asarray(entries["code"], np.uint64)]
        self.entry_proj = np.r_[self.entry_proj, np.asarray(entries["proj"], np.int16)]
        self.entry_x_proj = np.concatenate([self.entry_x_proj,
                                            np.asarray(entries["x_proj"], np.float32).reshape(n, self.entry_x_proj.shape[1])])
        for name in ("sample", "prev", "next"):
            column = f"entry_{name}"
            setattr(self, column, np.r_[getattr(self, column), np.asarray(entries[name], np.int32) + base])
        return row

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        """Write atomically (`jsonl.atomic_write`): a reader never sees half a database."""
        path = Path(path)
        meta = dict(self.meta)
        meta.update(format=FORMAT, version=VERSION, dof=self.dof, num_projections=self.num_projections,
                    side=self.side, problem_sources=self.problem_sources, saved=time.strftime("%Y-%m-%dT%H:%M:%S"))
        arrays = {name: np.asarray(getattr(self, name), dtype) for name, dtype in _ARRAYS.items()}
        with atomic_write(path) as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "FireDatabase":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"FIRE database {path} does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {name: data[name] for name in _ARRAYS if name in data.files}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # (EOFError: an empty file)
            raise DatabaseFormatError(f"{path}: not a FIRE database ({type(exc).__name__}: {exc})") from None
        if meta.get("format") != FORMAT:
            raise DatabaseFormatError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
        if int(meta.get("version", -1)) > VERSION:
            raise DatabaseFormatError(f"{path}: format version {meta.get('version')} is newer than this "
                                      f"firewarp reads ({VERSION})")
        sources = meta.pop("problem_sources", [])
        try:
            db = cls(dof=int(meta["dof"]), num_projections=int(meta["num_projections"]), side=float(meta["side"]),
                     problem_sources=sources, meta=meta, **arrays)
            db.check()
        except (KeyError, TypeError, ValueError) as exc:
            raise DatabaseFormatError(f"{path}: not a valid FIRE database ({exc})") from None
        return db

    def check(self) -> None:
        """Raise ValueError unless every array has its row count and every index is in range."""
        P, S, E = self.num_problems, len(self.samples), self.num_entries
        rows = {"problem_target": (P, self.dof), "problem_target_is_goal": (P,), "samples": (S, self.dof),
                "sample_problem": (S,), "sample_waypoint": (S,), "sample_critical": (S,), "entry_key": (E, 3),
                "entry_code": (E,),
                "entry_proj": (E,), "entry_x_proj": (E, self.num_projections), "entry_sample": (E,),
                "entry_prev": (E,), "entry_next": (E,)}
        for name, shape in rows.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, expected {shape}")
        if len(self.problem_sources) != P:
            raise ValueError(f"{len(self.problem_sources)} problem sources for {P} problems")
        bounds = {"sample_problem": P, "entry_problem": P, "pair_problems": P, "entry_sample": S, "entry_prev": S,
                  "entry_next": S, "entry_proj": self.num_projections, "similar": E, "dissimilar": E}
        for name, limit in bounds.items():
            values = getattr(self, name)
            if values.size and (values.min() < 0 or values.max() >= limit):
                raise ValueError(f"{name} holds indices outside [0, {limit})")
        for name in ("similar", "dissimilar"):
            if getattr(self, name).ndim != 2 or getattr(self, name).shape[1] != 2:
                raise ValueError(f"{name} must be (N, 2) entry pairs, got shape {getattr(self, name).shape}")

    def digest(self) -> str:
        """A short content hash (entries, samples, pairs): ties a trained model to its database."""
        import hashlib

        h = hashlib.sha1()
        for name in ("entry_code", "entry_key", "entry_proj", "samples", "similar", "dissimilar"):
            h.update(np.ascontiguousarray(getattr(self, name), dtype=_ARRAYS[name]).tobytes())
        return h.hexdigest()[:16]

    def info_lines(self) -> list[str]:
        grids = np.column_stack([np.asarray(self.entry_key, np.int64).reshape(self.num_entries, 3),
                                 np.asarray(self.entry_code, np.uint64).view(np.int64)])
        unique_grids = len(np.unique(grids, axis=0)) if self.num_entries else 0
        per_proj = np.bincount(self.entry_proj.astype(np.int64), minlength=self.num_projections) \
            if self.num_entries else np.zeros(self.num_projections, int)
        goal = int(self.problem_target_is_goal.sum())
        lines = [
            f"format           {FORMAT} v{self.meta.get('version', VERSION)}",
            (f"problems         {self.num_problems} (FLAME: no x_target)" if self.meta.get("flame") else
             f"problems         {self.num_problems} (x_target = goal for {goal}, start for {self.num_problems - goal})"),
            f"critical samples {int(self.sample_critical.sum())} (+ {int((~self.sample_critical).sum())} mining-only "
            f"path samples)",
            f"entries          {self.num_entries} (distinct local grids: {unique_grids}; retrieval uses "
            f"{len(self.retrieval_entries)})",
            (f"flame            {json.dumps(self.meta['flame'], sort_keys=True)}" if self.meta.get("flame") else
             f"entries/proj     {' '.join(str(int(n)) for n in per_proj)}"),
            f"pair problems    {len(self.pair_problems)}",
            f"similar pairs    {len(self.similar)}",
            f"dissimilar pairs {len(self.dissimilar)}",
            f"local grid side  {self.side:.3f} m",
        ]
        if self.meta.get("mining"):
            lines.append(f"mining config    {json.dumps(self.meta['mining'], sort_keys=True)}")
        if self.meta.get("pair_stats"):
            lines.append(f"pair mining      {json.dumps(self.meta['pair_stats'], sort_keys=True)}")
        return lines
