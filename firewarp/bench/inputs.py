"""An experiment's inputs: its problem sets (which problems run) and its experience files (checked and
loaded before any run, the paper's offline set-up)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..collision import Checker
from ..datasets.mbm import load_problem, parse_ids
from ..datasets.mbm import select_problems as select_files
from ..robot import JointLimitError, RobotModel
from .experiment import DATASETS, BenchError, Experiment, ExperimentError, ProblemSet
from .logs import ProblemRow, append_csv, read_csv
from .sensed import cloud_file, dataset_spec, sensed_workspace


def set_files(exp: Experiment, pset: ProblemSet):
    """The set's problem files (ids filter applied), or raises BenchError."""
    try:
        return select_files(exp.resolve(pset.path), parse_ids(pset.ids) if pset.ids else None)
    except (FileNotFoundError, ValueError) as exc:
        raise BenchError(f"set {pset.name}: {exc}") from None


def check_problem(exp: Experiment, files, device: str, pset: ProblemSet | None = None) -> tuple[bool, str]:
    """(valid, reason): start and goal within the limits (after MBM's ±π clamp) and collision-free
    (in a sensed set: against the problem's sensed cloud, voxel backend)."""
    robot = RobotModel.fetch_shared()
    try:
        problem = load_problem(files, robot)
        start, goal = robot.prepare_state(problem.start), robot.prepare_state(problem.goal)
    except (JointLimitError, ValueError) as exc:
        return False, f"{type(exc).__name__}: {exc}"
    where = ""
    if pset is not None and pset.sensed:
        try:
            checker = sensed_workspace(files, problem, robot, exp.sensed_dataset(pset)).checker(robot, device)
        except BenchError as exc:  # (a scene the dataset's cameras cannot be placed in, a damaged cloud)
            return False, f"no sensed cloud: {exc}"
        where = " in the sensed cloud"
    else:
        checker = Checker(robot, problem.scene, backend=exp.backend, device=device)
    ok = checker.valid_states(np.stack([start, goal]))
    for which, good, q in (("start", ok[0], start), ("goal", ok[1], goal)):
        if not good:
            return False, f"invalid {which}{where}: {', '.join(checker.explain(q)) or 'in collision'}"
    return True, ""


def workspace_file(pset: ProblemSet, files) -> Path:
    """What a problem's validity depends on besides its request: the scene file, or in a sensed
    set the problem's own cloud file where it has one (problems.csv rechecks when this changes)."""
    if pset.sensed and cloud_file(files).exists():
        return cloud_file(files).resolve()
    return files.scene.resolve()


def select_problems(exp: Experiment, out: Path, device: str, log: Callable[[str], None]) -> dict[str, list]:
    """{set: [ProblemFiles]} of the problems to run (valid start and goal; `count` of them), the
    checks cached in OUT/problems.csv."""
    cache_path = out / "problems.csv"
    cache = {(r.set, r.problem): r for r in map(ProblemRow.from_csv, read_csv(cache_path))}
    chosen: dict[str, list] = {}
    for pset in exp.sets:
        directory = exp.resolve(pset.path)
        if not directory.is_dir():  # only in --quick: check_inputs refuses it otherwise
            log(f"note: set {pset.name}: {directory} does not exist; skipped in --quick")
            continue
        picked, new_rows, invalid = [], [], []
        for f in set_files(exp, pset):
            if pset.count is not None and len(picked) >= pset.count:
                break
            scene = str(workspace_file(pset, f))
            row = cache.get((pset.name, f.id))
            if row is None or row.scene != scene:
                valid, reason = check_problem(exp, f, device, pset)
                row = ProblemRow(set=pset.name, problem=f.id, valid=valid, reason=reason, scene=scene)
                new_rows.append(row)
            if row.valid:
                picked.append(f)
            else:
                invalid.append(f"{f.id} ({row.reason})")
        append_csv(cache_path, new_rows)
        if invalid:
            log(f"set {pset.name}: {len(invalid)} problem(s) without a valid start/goal left out: "
                + "; ".join(invalid[:5]) + (" ..." if len(invalid) > 5 else ""))
        if pset.count is not None and len(picked) < pset.count:
            log(f"note: set {pset.name}: only {len(picked)} valid problem(s), {pset.count} asked for")
        chosen[pset.name] = picked
    return chosen


def pin_retrievers(exp: Experiment) -> float:
    """Load every database/encoder the experiment's samplers use before any run of a problem (not
    timed, the paper's offline step); returns the seconds spent (0 once all are loaded)."""
    return sum(replace(s, db=None if s.db is None else str(exp.resolve(s.db)),
                       model=None if s.model is None else str(exp.resolve(s.model))).preload(s.experience)
               for s in exp.samplers)


def check_inputs(exp: Experiment) -> None:
    """Refuse an experiment whose test sets or experience files are missing or unreadable (quick
    variants skip missing sets), loading the latter for the runs (`pin_retrievers`)."""
    missing = exp.missing_files()
    if missing:
        lines = "\n".join(f"  {s} {what}: {p}" for s, what, p in missing)
        raise BenchError(f"experience files missing:\n{lines}\n(build them as scripts/experiments/README.md "
                         f"describes, or run with --quick)")
    try:
        pin_retrievers(exp)  # a damaged database or model stops the run here, not problem by problem
    except (OSError, ValueError) as exc:
        raise BenchError(f"cannot load the experiment's experience files: {exc}") from None
    robot = RobotModel.fetch_shared()
    for pset in exp.sets:
        directory = exp.resolve(pset.path)
        if not directory.is_dir():
            if exp.is_quick:
                continue
            raise BenchError(f"set {pset.name}: problem directory {directory} does not exist "
                             f"(see scripts/experiments/README.md for how to generate it)")
        malformed = []
        for files in set_files(exp, pset):  # readable files (a colliding start is the problem's, not an error)
            try:
                load_problem(files, robot)
            except ValueError as exc:  # (ProblemFormatError, and anything else a bad file raises)
                malformed.append(f"  {exc}")
        if malformed:
            raise BenchError(f"set {pset.name}: {len(malformed)} malformed problem(s):\n" + "\n".join(malformed[:10]))
        if pset.sensed:
            check_sensed_set(exp, pset)


def check_sensed_set(exp: Experiment, pset: ProblemSet) -> None:
    """A sensed set's clouds can be had: every problem has its cloud file, or the set names (or its
    folder is) a dataset whose cameras render them."""
    dataset = exp.sensed_dataset(pset)
    if dataset is not None:
        dataset_spec(dataset)  # (has cameras)
        return
    lacking = [f.id for f in set_files(exp, pset) if not cloud_file(f).exists()]
    if lacking:
        raise ExperimentError(
            f"set {pset.name}: sensed, but {len(lacking)} problem(s) (e.g. {lacking[0]}) have no scene_sensedNNNN.npy "
            f"and its folder {exp.resolve(pset.path).name!r} is not an MBM dataset ({', '.join(DATASETS)}): "
            f"add dataset: NAME to render them")
