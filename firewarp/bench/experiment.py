"""Benchmark experiments as YAML files (`scripts/experiments/*.yaml`), read into dataclasses.

An experiment is planners x samplers x test sets x seeds, each run with one time limit::

    name: small
    time_limit: 20.0          # seconds per run, retrieval included
    memory_limit: 8192        # MB per run (OMPL's Benchmark)
    seeds: 1                  # runs per (problem, planner, sampler): Benchmark's runCount
    seed: 1                   # base of the per-run kernel seeds
    backend: primitives       # collision backend: primitives | voxels
    planners:                 # planner: rrtc | biest | ompl:<Planner>; range: null (OMPL's rule) | tuned | number;
                              # optional: dynamic_domain, simplify, max_nodes (per tree, default 2^19)
      - {name: rrtc-tuned, planner: rrtc, range: tuned}
    samplers:                 # kind: uniform | fire | flame | static | mpnet; db / model: files (mpnet: model only);
                              # optional: mix (lambda, default 0.5), sigma2 (default 0.2),
                              # concurrent (retrieve while planning starts uniformly; default false),
                              # experience (gmm, the paper's, default | connect: firewarp's, rrtc only)
      - {name: fire, kind: fire, db: data/small_db.npz, model: data/small_model.pt}
      - {name: mpnet, kind: mpnet, model: data/mpnet_small.pt}     # 'firewarp train-mpnet'
    sets:                     # directories of MBM sceneNNNN/requestNNNN pairs; optional: sensed, dataset
      - {name: small-mbm, path: ${SHARED}/mbm/problems/bookshelf_small, ids: "1-50", count: null}
      - {name: small-sensed, path: data/small_test, sensed: true, dataset: bookshelf_small}
    baseline: uniform         # the sampler the summary's ratios divide by
    plot: {x: planner}        # box plot groups: planner | group (the samplers' `group` field); xlabel
    quick: {...}              # overrides for --quick (see QuickSpec)

A set with `sensed: true` is planned and validated against each problem's sensed point cloud with
the voxel backend (whatever `backend` says; that is for the other sets): its `scene_sensedNNNN.npy`
(`firewarp generate --sensed`), else a cloud rendered from the geometric scene by the cameras of
`dataset` (default: the set folder's name when it is one of `datasets.spec.DATASETS`), see
`bench.sensed`.

Relative paths are relative to the repository root (the folder holding pyproject.toml above the
YAML file; else the current directory). `${SHARED}` is `$FIREWARP_SHARED` if set, else
`<repo>/../shared/data`; `${REPO}` is the repository root.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from .. import yamlio
from ..datasets.spec import DATASETS
from ..fire.retrieval import RetrievalConfig
from ..planning.samplers import SAMPLER_KINDS, Experience
from ..query import SamplerSpec as PlanSamplerSpec

KERNEL_PLANNERS = ("rrtc", "biest")
PLOT_X = ("planner", "group")
YAML_KEYS = ("name", "description", "time_limit", "memory_limit", "seeds", "seed", "backend", "baseline", "plot",
             "paper_time_limit", "planners", "samplers", "sets", "quick")
DEFAULT_MAX_NODES = 1 << 19


class ExperimentError(ValueError):
    """An experiment file that cannot be used (the message says what and where)."""


class BenchError(RuntimeError):
    """A benchmark that cannot run (missing data, settings that contradict an earlier run)."""


@dataclass(frozen=True)
class PlannerSpec:
    name: str  # label in logs, CSV and plots (e.g. rrtc-tuned)
    planner: str  # rrtc | biest | ompl:<Planner>
    range: Any = None  # None (OMPL's default rule), "tuned" or a number
    dynamic_domain: bool = False  # rrtc only (off in the paper's settings)
    simplify: bool = True  # kernel planners: shortcut + dense re-validation
    # Kernel planners: nodes per tree. Full trees restart the search with fresh ones (the run's note
    # says how often), so they should not fill before the time limit: 2^19 holds ~20 s of
    # RRT-Connect here (~40 us/iteration).
    max_nodes: int = DEFAULT_MAX_NODES

    @property
    def is_kernel(self) -> bool:
        return self.planner in KERNEL_PLANNERS


def default_label(kind: str, concurrent: bool = False) -> str:
    """A sampler's legend label without `method`: its kind (", concurrent" for a concurrent retrieval)."""
    return f"{kind}, concurrent" if concurrent else kind


@dataclass(frozen=True, kw_only=True)
class SamplerSpec(PlanSamplerSpec):
    """A sampler of an experiment: `firewarp plan`'s sampler settings under a unique name."""

    name: str  # label (unique), e.g. fire or fire-500/1500
    method: str | None = None  # legend label in plots (default: kind)
    group: str | None = None  # x-axis group in plots with plot.x = group (e.g. the DB mix)
    # how a kernel planner uses the experience: the paper's GMM, or firewarp's CONNECT (rrtc only:
    # the goal tree's mixture over the samples nearest the goal; `plan --experience connect`)
    experience: Experience = Experience.GMM

    def config(self) -> RetrievalConfig:
        """What is retrieved for this sampler and the mixture made of it (the experience's defaults)."""
        return self.retrieval_config(self.experience)

    @property
    def label(self) -> str:
        return self.method or default_label(self.kind, self.concurrent)

    def files(self) -> list[tuple[str, str]]:
        """[(what, path)] of the files this sampler needs."""
        out = []
        if self.kind not in ("uniform", "mpnet"):
            out.append(("db", self.db))
        if self.kind in ("fire", "mpnet"):
            out.append(("model", self.model))
        return out


@dataclass(frozen=True)
class ProblemSet:
    name: str
    path: str
    ids: str | None = None  # '1-50', '1,3,7' (None: all)
    count: int | None = None  # at most this many problems with a valid start and goal (in id order)
    sensed: bool = False  # plan and validate against the problems' sensed clouds (voxel backend)
    dataset: str | None = None  # whose cameras render a cloud a problem lacks (None: the folder's name)


@dataclass(frozen=True)
class ExperienceSpec:
    """--quick: the tiny database + model built when the experiment's files are missing."""

    path: str  # problems to solve and mine
    ids: str = "1-6"
    epochs: int = 3
    solve_time_limit: float = 5.0


@dataclass(frozen=True)
class QuickSpec:
    """What --quick changes: a few problems, short limits (the test suite runs it)."""

    time_limit: float = 1.0
    seeds: int = 1
    planners: tuple[str, ...] | None = None  # names kept (None: all)
    samplers: tuple[str, ...] | None = None
    sets: tuple[ProblemSet, ...] | None = None  # replaces the sets (None: the experiment's, with count)
    count: int | None = 2  # per set
    experience: ExperienceSpec | None = None


@dataclass(frozen=True)
class Experiment:
    name: str
    planners: tuple[PlannerSpec, ...]
    samplers: tuple[SamplerSpec, ...]
    sets: tuple[ProblemSet, ...]
    description: str = ""
    time_limit: float = 20.0
    memory_limit: float = 8192.0
    seeds: int = 1
    seed: int = 1
    backend: str = "primitives"
    baseline: str = "uniform"
    plot_x: str = "planner"
    plot_xlabel: str = ""
    paper_time_limit: float | None = None  # the paper's limit, for the record
    quick: QuickSpec | None = None
    source: str | None = None  # the YAML file
    root: str = "."  # repository root (relative paths resolve against it)
    is_quick: bool = False

    # ------------------------------------------------------------------ derived
    def combos(self) -> list[tuple[PlannerSpec, SamplerSpec]]:
        """(planner, sampler) pairs that run: sampler-major (so retrievers switch least);
        OMPL's own planners only with the uniform sampler, CONNECT samplers with rrtc alone."""
        return [(p, s) for s in self.samplers for p in self.planners
                if (p.is_kernel or s.kind == "uniform") and (s.experience is Experience.GMM or p.planner == "rrtc")]

    def resolve(self, path: str | None) -> Path | None:
        return None if path is None else resolve_path(path, Path(self.root))

    def problem_set(self, name: str) -> ProblemSet:
        for pset in self.sets:
            if pset.name == name:
                return pset
        raise ExperimentError(f"{self.source or 'experiment'}: no set {name!r}")

    def set_backend(self, pset: ProblemSet) -> str:
        """The collision backend of a set's runs: voxels for a sensed set (a cloud has no primitives)."""
        return "voxels" if pset.sensed else self.backend

    def sensed_dataset(self, pset: ProblemSet) -> str | None:
        """The dataset whose cameras render a sensed set's missing clouds: the set's `dataset`, else its
        folder's name when that is one of the MBM datasets, else None."""
        if pset.dataset is not None:
            return pset.dataset
        name = self.resolve(pset.path).name
        return name if name in DATASETS else None

    def missing_files(self) -> list[tuple[str, str, Path]]:
        """[(sampler, what, path)] of experience files that do not exist."""
        out = []
        for s in self.samplers:
            for what, p in s.files():
                path = self.resolve(p)
                if path is None or not path.is_file():
                    out.append((s.name, what, path))
        return out

    def to_dict(self) -> dict:
        """Plain data (JSON's types): the run manifest."""
        from dataclasses import asdict
        from enum import Enum

        return asdict(self, dict_factory=lambda items: {k: v.value if isinstance(v, Enum) else v for k, v in items})

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path: str | Path, quick: bool = False) -> "Experiment":
        path = Path(path)
        try:
            data = yamlio.safe_load(path.read_text())
        except OSError as exc:
            raise ExperimentError(f"cannot read experiment {path}: {exc}") from None
        except yaml.YAMLError as exc:
            raise ExperimentError(f"{path}: not YAML: {exc}") from None
        exp = cls.from_dict(data, source=str(path), root=str(find_root(path)))
        return exp.quick_variant() if quick else exp

    @classmethod
    def from_dict(cls, data: dict, source: str | None = None, root: str = ".") -> "Experiment":
        where = source or "experiment"
        if not isinstance(data, dict):
            raise ExperimentError(f"{where}: expected a mapping at the top level")
        unknown = sorted(set(data) - set(YAML_KEYS))
        if unknown:
            raise ExperimentError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(YAML_KEYS)}")
        for key in ("name", "planners", "samplers", "sets"):
            if not data.get(key):
                raise ExperimentError(f"{where}: '{key}' is required")
        planners = tuple(_planner(p, where) for p in _list(data["planners"], "planners", where))
        samplers = tuple(_sampler(s, where) for s in _list(data["samplers"], "samplers", where))
        sets = tuple(_set(s, where) for s in _list(data["sets"], "sets", where))
        plot = data.get("plot") or {}
        if not isinstance(plot, dict) or set(plot) - {"x", "xlabel"}:
            raise ExperimentError(f"{where}: plot must be a mapping of x and xlabel, got {plot!r}")
        exp = cls(name=str(data["name"]), planners=planners, samplers=samplers, sets=sets,
                  description=str(data.get("description", "")).strip(),
                  time_limit=_positive(data.get("time_limit", 20.0), "time_limit", where),
                  memory_limit=_positive(data.get("memory_limit", 8192.0), "memory_limit", where),
                  seeds=_count(data.get("seeds", 1), "seeds", where),
                  seed=_integer(data.get("seed", 1), "seed", where), backend=str(data.get("backend", "primitives")),
                  baseline=str(data.get("baseline", "uniform")), plot_x=str(plot.get("x", "planner")),
                  plot_xlabel=str(plot.get("xlabel", "")),
                  paper_time_limit=data.get("paper_time_limit"),
                  quick=_quick(data.get("quick"), where), source=source, root=root)
        exp.check(where)
        return exp

    def check(self, where: str = "experiment") -> None:
        for what, items in (("planner", self.planners), ("sampler", self.samplers), ("set", self.sets)):
            names = [i.name for i in items]
            dupes = sorted({n for n in names if names.count(n) > 1})
            if dupes:
                raise ExperimentError(f"{where}: duplicate {what} name(s) {', '.join(dupes)}")
        if self.backend not in ("primitives", "voxels"):
            raise ExperimentError(f"{where}: backend must be primitives or voxels, got {self.backend!r}")
        if self.baseline not in {s.name for s in self.samplers}:
            raise ExperimentError(f"{where}: baseline {self.baseline!r} is not one of the samplers")
        if self.plot_x not in PLOT_X:
            raise ExperimentError(f"{where}: plot.x must be one of {', '.join(PLOT_X)}")
        if not self.combos():
            raise ExperimentError(f"{where}: no (planner, sampler) pair runs (OMPL planners take only uniform)")

    def quick_variant(self) -> "Experiment":
        q = self.quick or QuickSpec()
        where = self.source or "experiment"
        planners = _keep(self.planners, q.planners, "planners", f"{where}: quick")
        samplers = _keep(self.samplers, q.samplers, "samplers", f"{where}: quick")
        sets = q.sets if q.sets is not None else self.sets
        if q.count is not None:
            sets = tuple(replace(s, count=q.count if s.count is None else min(s.count, q.count)) for s in sets)
        exp = replace(self, name=f"{self.name}-quick", planners=planners, samplers=samplers, sets=sets,
                      time_limit=q.time_limit, seeds=q.seeds, is_quick=True)
        exp.check(f"{where} (quick)")
        return exp

    def subset(self, planners: list[str] | None = None, sets: list[str] | None = None,
               samplers: list[str] | None = None, seed: int | None = None) -> "Experiment":
        """Only the named planners, sets and samplers (the baseline always kept), optionally with
        another base seed: rerun some of them, or the same with fresh kernel seeds, into another
        output directory."""
        where = self.source or "experiment"
        if samplers is not None and self.baseline not in samplers:
            samplers = [self.baseline, *samplers]  # the ratios divide by it
        exp = replace(self, planners=_keep(self.planners, planners, "planners", f"--planners of {where}"),
                      sets=_keep(self.sets, sets, "sets", f"--sets of {where}"),
                      samplers=_keep(self.samplers, samplers, "samplers", f"--samplers of {where}"),
                      seed=self.seed if seed is None else int(seed))
        exp.check(where)
        return exp


def _keep(items, names, what, where):
    """The items named in `names` (all when None); unknown names are an error."""
    if names is None:
        return items
    known = {i.name for i in items}
    bad = [n for n in names if n not in known]
    if bad:
        raise ExperimentError(f"{where}: unknown {what} {', '.join(bad)} (known: {', '.join(sorted(known))})")
    return tuple(i for i in items if i.name in names)


# ---------------------------------------------------------------------------------- paths
def find_root(path: Path) -> Path:
    """The repository root: the nearest folder above `path` holding pyproject.toml (else cwd)."""
    for parent in Path(path).resolve().parents:
        if (parent / "pyproject.toml").is_file():
            return parent
    return Path.cwd()


def shared_dir(root: Path) -> Path:
    env = os.environ.get("FIREWARP_SHARED")
    return Path(env).expanduser() if env else Path(root) / ".." / "shared" / "data"


def resolve_path(text: str, root: Path) -> Path:
    def sub(m):
        key = m.group(1)
        if key == "SHARED":
            return str(shared_dir(root))
        if key == "REPO":
            return str(root)
        value = os.environ.get(key)
        if value is None:
            raise ExperimentError(f"path {text!r}: ${{{key}}} is not set")
        return value

    expanded = Path(re.sub(r"\$\{(\w+)\}", sub, str(text))).expanduser()
    return expanded if expanded.is_absolute() else (Path(root) / expanded)


# ---------------------------------------------------------------------------------- parsing
def _list(value, key, where):
    if not isinstance(value, (list, tuple)):
        raise ExperimentError(f"{where}: '{key}' must be a list")
    return value


def _positive(value, key, where) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ExperimentError(f"{where}: {key} must be a number, got {value!r}") from None
    if not number > 0:
        raise ExperimentError(f"{where}: {key} must be positive, got {number}")
    return number


def _count(value, key, where) -> int:
    """A whole number >= 1."""
    number = _integer(value, key, where)
    if number < 1:
        raise ExperimentError(f"{where}: {key} must be at least 1, got {number}")
    return number


def _integer(value, key, where) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, str)) or not str(value).strip().lstrip("-").isdigit():
        raise ExperimentError(f"{where}: {key} must be a whole number, got {value!r}")
    return int(value)


def _mapping(item, what, where, allowed) -> dict:
    if isinstance(item, str):
        item = {"name": item}
    if not isinstance(item, dict):
        raise ExperimentError(f"{where}: each {what} must be a mapping, got {item!r}")
    unknown = sorted(set(item) - set(allowed))
    if unknown:
        raise ExperimentError(f"{where}: {what} {item.get('name', '?')!r}: unknown key(s) {', '.join(unknown)}; "
                              f"known: {', '.join(allowed)}")
    if not item.get("name"):
        raise ExperimentError(f"{where}: a {what} needs a name: {item!r}")
    return item


def _planner(item, where) -> PlannerSpec:
    item = _mapping(item, "planner", where, [f.name for f in fields(PlannerSpec)])
    planner = str(item.get("planner", item["name"]))
    if planner not in KERNEL_PLANNERS and not planner.startswith("ompl:"):
        raise ExperimentError(f"{where}: planner {item['name']!r}: planner must be rrtc, biest or ompl:<Planner>, "
                              f"got {planner!r}")
    if planner.startswith("ompl:"):
        from ..planning.ompl_planners import UnknownPlannerError, canonical_name

        try:
            planner = canonical_name(planner)
        except UnknownPlannerError as exc:
            raise ExperimentError(f"{where}: planner {item['name']!r}: {exc}") from None
    rng = item.get("range")
    if rng is not None and str(rng).lower() != "tuned":
        rng = _positive(rng, f"planner {item['name']!r} range", where)
    if item.get("dynamic_domain") and planner != "rrtc":
        raise ExperimentError(f"{where}: planner {item['name']!r}: dynamic_domain is for rrtc only")
    return PlannerSpec(name=str(item["name"]), planner=planner, range=rng,
                       dynamic_domain=bool(item.get("dynamic_domain", False)),
                       simplify=bool(item.get("simplify", True)),
                       max_nodes=_count(item.get("max_nodes", DEFAULT_MAX_NODES), "max_nodes", where))


def _sampler(item, where) -> SamplerSpec:
    # (the query options an experiment's runs do not honour -- targets, near, components, defer, interim, enclosed -- are refused)
    item = _mapping(item, "sampler", where, ["name", "kind", "db", "model", "mix", "sigma2", "concurrent", "experience",
                                             "method", "group"])
    kind = str(item.get("kind", item["name"]))
    if kind not in SAMPLER_KINDS:
        raise ExperimentError(f"{where}: sampler {item['name']!r}: kind must be one of {', '.join(SAMPLER_KINDS)}")
    mixture = {}
    for key in ("mix", "sigma2"):
        if item.get(key) is not None:
            if kind == "uniform":
                raise ExperimentError(f"{where}: sampler {item['name']!r}: {key} is for fire, flame or static "
                                      f"(and mpnet)")
            mixture[key] = _positive(item[key], f"sampler {item['name']!r} {key}", where)
    if not mixture.get("mix", 0.5) < 1:
        raise ExperimentError(f"{where}: sampler {item['name']!r}: mix (lambda) must be below 1 "
                              f"(uniform samples keep the planner complete), got {mixture['mix']}")
    concurrent = item.get("concurrent", False)
    if not isinstance(concurrent, bool):
        raise ExperimentError(f"{where}: sampler {item['name']!r}: concurrent must be true or false, "
                              f"got {concurrent!r}")
    if concurrent and kind == "uniform":
        raise ExperimentError(f"{where}: sampler {item['name']!r}: concurrent is for fire, flame or static (and mpnet)")
    try:
        experience = Experience(str(item.get("experience", Experience.GMM.value)))
    except ValueError:
        raise ExperimentError(f"{where}: sampler {item['name']!r}: experience must be one of "
                              f"{', '.join(e.value for e in Experience)}, got {item.get('experience')!r}") from None
    if experience is not Experience.GMM and kind == "uniform":
        raise ExperimentError(f"{where}: sampler {item['name']!r}: experience is for fire, flame, static or mpnet")
    spec = SamplerSpec(name=str(item["name"]), kind=kind, db=item.get("db"), model=item.get("model"),
                       method=item.get("method"), group=None if item.get("group") is None else str(item["group"]),
                       concurrent=concurrent, experience=experience, **mixture)
    for what, p in spec.files():
        if not p:
            raise ExperimentError(f"{where}: sampler {spec.name!r} ({kind}) needs '{what}'")
    if kind == "mpnet" and spec.db is not None:
        raise ExperimentError(f"{where}: sampler {spec.name!r} (mpnet) reads no database: drop 'db' (MPNet "
                              f"predicts its samples from 'model')")
    return spec


def _set(item, where) -> ProblemSet:
    item = _mapping(item, "set", where, [f.name for f in fields(ProblemSet)])
    if not item.get("path"):
        raise ExperimentError(f"{where}: set {item['name']!r} needs a path")
    ids = item.get("ids")
    if ids is not None:
        from ..datasets.mbm import parse_ids

        try:
            parse_ids(str(ids))
        except ValueError as exc:
            raise ExperimentError(f"{where}: set {item['name']!r}: {exc}") from None
    count = item.get("count")
    sensed = item.get("sensed", False)
    if not isinstance(sensed, bool):
        raise ExperimentError(f"{where}: set {item['name']!r}: sensed must be true or false, got {sensed!r}")
    dataset = item.get("dataset")
    if dataset is not None:
        dataset = str(dataset)
        if not sensed:
            raise ExperimentError(f"{where}: set {item['name']!r}: dataset (whose cameras render the clouds) "
                                  "is for sensed sets")
        if dataset not in DATASETS:
            raise ExperimentError(f"{where}: set {item['name']!r}: unknown dataset {dataset!r}; "
                                  f"known: {', '.join(DATASETS)}")
    return ProblemSet(name=str(item["name"]), path=str(item["path"]), ids=None if ids is None else str(ids),
                      count=None if count is None else _count(count, "count", where), sensed=sensed,
                      dataset=dataset)


def _quick(item, where) -> QuickSpec | None:
    if item is None:
        return None
    if not isinstance(item, dict):
        raise ExperimentError(f"{where}: 'quick' must be a mapping")
    allowed = {f.name for f in fields(QuickSpec)}
    unknown = sorted(set(item) - allowed)
    if unknown:
        raise ExperimentError(f"{where}: quick: unknown key(s) {', '.join(unknown)}")
    names = lambda key: None if item.get(key) is None else tuple(str(n) for n in item[key])  # noqa: E731
    sets = None if item.get("sets") is None else tuple(_set(s, where) for s in _list(item["sets"], "quick.sets", where))
    experience = item.get("experience")
    if experience is not None:
        if not isinstance(experience, dict) or not experience.get("path"):
            raise ExperimentError(f"{where}: quick.experience needs a path (problems to build a tiny DB from)")
        unknown = sorted(set(experience) - {f.name for f in fields(ExperienceSpec)})
        if unknown:
            raise ExperimentError(f"{where}: quick.experience: unknown key(s) {', '.join(unknown)}")
        from ..datasets.mbm import parse_ids

        ids = str(experience.get("ids", "1-6"))
        try:
            parse_ids(ids)
        except ValueError as exc:
            raise ExperimentError(f"{where}: quick.experience.ids: {exc}") from None
        experience = ExperienceSpec(
            path=str(experience["path"]), ids=ids,
            epochs=_count(experience.get("epochs", 3), "quick.experience.epochs", where),
            solve_time_limit=_positive(experience.get("solve_time_limit", 5.0), "quick.experience.solve_time_limit",
                                       where))
    return QuickSpec(time_limit=_positive(item.get("time_limit", 1.0), "quick.time_limit", where),
                     seeds=_count(item.get("seeds", 1), "quick.seeds", where),
                     planners=names("planners"), samplers=names("samplers"), sets=sets,
                     count=None if item.get("count") is None else _count(item["count"], "quick.count", where),
                     experience=experience)
