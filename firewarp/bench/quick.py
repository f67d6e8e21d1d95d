"""--quick's experience: a tiny database and encoder in place of missing experience files (a plumbing
check, not the paper's training): `firewarp solve` a few problems, `mine` them, `train` a few epochs
(and, for an experiment with an MPNet sampler, `train-mpnet` a few epochs on the same paths)."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Callable

import torch

from ..datasets.mbm import list_problems, load_problem, parse_ids
from ..datasets.solve import SolveOptions, solve_directory
from ..fire.database import FireDatabase
from ..fire.encoder import FireEncoder, save_model
from ..fire.flame import FlameConfig, add_flame_experiences, new_flame_database
from ..fire.mining import MiningConfig, add_experiences, config_dict, mine_pairs, read_paths, record_path
from ..fire.mpnet import MpnetTrainConfig, build_path_data, train_mpnet
from ..fire.train import TrainConfig, TrainingError, train
from ..robot import RobotModel
from .experiment import BenchError, Experiment


def build_tiny_experience(exp: Experiment, out: Path, device: str,
                          log: Callable[[str], None]) -> tuple[Path, Path, Path]:
    """(database, encoder, FLAME database) under `out` from the problems of `exp.quick.experience`:
    solved (kernel RRT-Connect), mined (Alg. 1 + 2; FLAME's Alg. 1) and trained; reused while its
    stamp matches the settings."""
    spec = exp.quick.experience if exp.quick else None
    if spec is None:
        raise BenchError("--quick needs the experiment's DB/model files or a quick.experience section")
    directory = exp.resolve(spec.path)
    if not directory.is_dir():
        raise BenchError(f"quick.experience: {directory} does not exist")
    out.mkdir(parents=True, exist_ok=True)
    db_path, model_path, flame_path = out / "db.npz", out / "model.pt", out / "flame.npz"
    stamp = out / "built.json"
    wanted = {"path": str(directory.resolve()), "ids": spec.ids, "epochs": spec.epochs}
    if (db_path.is_file() and model_path.is_file() and flame_path.is_file() and stamp.is_file()
            and json.loads(stamp.read_text()) == wanted):
        return db_path, model_path, flame_path
    t0 = time.perf_counter()
    robot = RobotModel.fetch_shared()
    paths_file = out / "paths.jsonl"
    try:
        solve_directory(directory, paths_file, SolveOptions(time_limit=spec.solve_time_limit, device=device),
                        workers=1, ids=parse_ids(spec.ids), progress=False)
    except (FileNotFoundError, ValueError) as exc:  # (ids it lacks, a paths file of another kind)
        raise BenchError(f"quick.experience: {exc}") from None
    records = sorted(read_paths(paths_file), key=lambda r: int(r["problem"]))
    if not records:
        raise BenchError(f"quick.experience: none of {directory} {spec.ids} was solved")
    files = {f.id: f for f in list_problems(directory)}
    problems = [load_problem(files[int(r["problem"])], robot) for r in records]
    paths = [record_path(r, robot) for r in records]
    cfg = MiningConfig(seed=0)
    db = FireDatabase(dof=robot.dof, num_projections=len(robot.projection_links), side=cfg.side_voxels * 0.02)
    scenes = add_experiences(db, problems, paths, robot, cfg, backend=exp.backend, device=device)
    db.meta["mining"] = config_dict(cfg)
    db.meta["sources"] = [str(directory.resolve())]
    mine_pairs(db, scenes, robot, cfg, backend=exp.backend, device=device)
    db.save(db_path)
    flame = new_flame_database(robot)
    add_flame_experiences(flame, problems, paths, robot, FlameConfig(seed=0), backend=exp.backend, device=device)
    flame.meta["sources"] = [str(directory.resolve())]
    flame.save(flame_path)
    note = ""
    try:
        train(db, model_path, TrainConfig(epochs=spec.epochs), resume=False, progress=False, log=_silent)
    except TrainingError as exc:  # too few pairs in a tiny database: an untrained (normalised) encoder
        torch.manual_seed(0)
        model = FireEncoder()
        model.set_normalization(db.entry_features())
        save_model(model_path, model, {"radius": TrainConfig().radius, "untrained": True})
        note = f" (untrained encoder: {exc})"
    stamp.write_text(json.dumps(wanted))
    log(f"quick: built a tiny experience database ({db.num_problems} problems, {db.num_entries} entries, "
        f"{len(db.similar)} similar pairs) and encoder from {directory.name} {spec.ids} in "
        f"{time.perf_counter() - t0:.1f} s{note}")
    return db_path, model_path, flame_path


def build_tiny_mpnet(exp: Experiment, out: Path, log: Callable[[str], None]) -> Path:
    """An MPNet model under `out` trained a few epochs (`quick.experience.epochs`) on the paths that
    `build_tiny_experience` solved there; reused while its stamp matches."""
    spec = exp.quick.experience
    directory = exp.resolve(spec.path)
    model_path, stamp = out / "mpnet.pt", out / "mpnet-built.json"
    wanted = {"path": str(directory.resolve()), "ids": spec.ids, "epochs": spec.epochs}
    if model_path.is_file() and stamp.is_file() and json.loads(stamp.read_text()) == wanted:
        return model_path
    t0 = time.perf_counter()
    robot = RobotModel.fetch_shared()
    records = sorted(read_paths(out / "paths.jsonl"), key=lambda r: int(r["problem"]))
    files = {f.id: f for f in list_problems(directory)}
    problems = [load_problem(files[int(r["problem"])], robot) for r in records]
    data = build_path_data(problems, [record_path(r, robot) for r in records], robot)
    metrics = train_mpnet(data, model_path, robot, MpnetTrainConfig(epochs=spec.epochs), resume=False, log=_silent)
    stamp.write_text(json.dumps(wanted))
    log(f"quick: trained a tiny MPNet ({data.num_problems} problems, {len(data.x)} waypoint pairs, "
        f"{spec.epochs} epochs, loss {metrics['train_loss']:.3f}) in {time.perf_counter() - t0:.1f} s")
    return model_path


def prepare_quick(exp: Experiment, out: Path, device: str, log: Callable[[str], None]) -> tuple[Experiment, list[str]]:
    """--quick: substitute a tiny DB/model for missing experience files (or, without a
    quick.experience section, skip the samplers that miss them). Returns (experiment, notes)."""
    missing = exp.missing_files()
    if not missing:
        return exp, []
    names = sorted({m[0] for m in missing})
    if exp.quick is None or exp.quick.experience is None:
        keep = tuple(s for s in exp.samplers if s.name not in names)
        note = (f"quick: experience files missing ({', '.join(str(m[2]) for m in missing)}); samplers "
                f"{', '.join(names)} skipped")
        log(note)
        return dataclasses.replace(exp, samplers=keep), [note]
    # Absolute: the experiment resolves relative experience paths against its root, not the cwd.
    db, model, flame = build_tiny_experience(exp, out.absolute() / "quick-experience", device, log)
    mpnet = (build_tiny_mpnet(exp, out.absolute() / "quick-experience", log)
             if any(s.kind == "mpnet" and s.name in names for s in exp.samplers) else None)
    samplers = tuple(dataclasses.replace(s, db=None if s.kind == "mpnet" else  # (mpnet: a model only)
                                         {"uniform": s.db, "flame": str(flame)}.get(s.kind, str(db)),
                                         model={"fire": str(model), "mpnet": str(mpnet)}.get(s.kind, s.model))
                     if s.name in names else s for s in exp.samplers)
    note = (f"quick: experience files missing ({', '.join(sorted({str(m[2]) for m in missing}))}); samplers "
            f"{', '.join(names)} use a tiny database and encoder built from "
            f"{exp.resolve(exp.quick.experience.path).resolve()} "
            f"{exp.quick.experience.ids} (plumbing check, not the paper's training)")
    log(note)
    return dataclasses.replace(exp, samplers=samplers), [note]


def _silent(message: str) -> None:
    """Training's log, unused: the tiny experience's one line says what was built."""
