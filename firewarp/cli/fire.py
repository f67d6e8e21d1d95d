"""Click commands of FIRE: `mine`, `train`, `train-mpnet` (the MPNet-SMP baseline) and the `db` group
(`db info`).

Plain click objects, loaded on first use through `firewarp.cli.LAZY_COMMANDS`.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from .options import FiniteFloatRange, device_callback, hold_exclusive, make_executor, ray_option
from .options import fail as _fail


def _progress_enabled(flag) -> bool:
    return sys.stderr.isatty() if flag is None else bool(flag)


@click.command("mine", short_help="Build the experience database (Alg. 1) and mine training pairs (Alg. 2); "
                                  "--flame: FLAME's database.")
@click.argument("directories", metavar="DIRECTORY...", nargs=-1, required=True,
                type=click.Path(path_type=Path, file_okay=False))
@click.option("--paths", "paths_files", multiple=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Solved paths (JSON Lines from 'firewarp solve'), one per DIRECTORY in order. "
                   "Default: DIRECTORY/paths.jsonl.")
@click.option("--out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Database file to write (by one firewarp process at a time).")
@click.option("--append", is_flag=True,
              help="Add these problems' experiences to an existing --out (no pair mining, no retraining).")
@click.option("--overwrite", is_flag=True, help="Replace an existing --out.")
@click.option("--pair-problems", type=click.IntRange(min=0), default=None,
              help="Mine similar/dissimilar pairs among the first N problems (directories in order, each by id). "
                   "Default: all; "
                   "0: none.")
@click.option("--near-draws", type=click.IntRange(min=1), default=None,
              help="Alg. 2's N: draws x_near ~ N(x_j, sigma^2) per candidate pair (default 100).")
@click.option("--target-samples", type=click.IntRange(min=1), default=None,
              help="TARGET's samples near each of x_g and x_s (default 100).")
@click.option("--sigma2", type=FiniteFloatRange(min=0, min_open=True), default=None,
              help="The paper's sigma^2 in Alg. 2's rule ||x_i - x_j|| < 10 sigma^2 (default 0.2).")
@click.option("--draw-sigma", type=FiniteFloatRange(min=0, min_open=True), default=None,
              help="Standard deviation of TARGET's and Alg. 2's Gaussian draws (default 0.2: FLAME's code 'sigma', "
                   "which the paper reports as sigma^2 = 0.2).")
@click.option("--path-step", type=FiniteFloatRange(min=0), default=None,
              help="Mining-only path samples every <= this (joint space) between critical samples, for pairs "
                   "and training, never retrieved (default 0.2; 0: the paper's critical samples only).")
@click.option("--neighbourhood", type=click.Choice(("face", "cube")), default=None,
              help="Alg. 2's grid-centre check: face = ||v_i - v_j||_1 <= lw_side (the paper, default); cube = "
                   "the 26 neighbours too (a deviation: ~2x the pairs).")
@click.option("--flame", is_flag=True,
              help="Build FLAME's database instead (Chamzas et al. 2021, as KavrakiLab/pyre's flame.cpp): each critical "
                   "sample of the shortcut path tied to every occupied local grid the robot's body (its collision "
                   "spheres) touches there; no TARGET, no pairs. The database --sampler flame reads.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--backend", type=click.Choice(("primitives", "voxels")), default="primitives", show_default=True,
              help="Collision backend for shortcutting, TARGET and VALID.")
@click.option("--device", default=None, callback=device_callback,
              help="Warp device (cpu, cuda, cuda:N); default: CUDA if present.")
@ray_option("every core")
@click.option("--progress/--no-progress", default=None, help="Progress bars (default: on a terminal).")
def mine(directories, paths_files, out: Path, append: bool, overwrite: bool, pair_problems, near_draws,
         target_samples, sigma2, draw_sigma, path_step, neighbourhood, flame: bool, seed: int, backend: str, device,
         ray_address, progress) -> None:
    """Build FIRE's experience database (Alg. 1) and mine training pairs (Alg. 2) from the solved
    problems of one or more directories (e.g. one per scene type: retrieval picks what is relevant).

    With --ray, Alg. 2's VALID checks run partitioned by problem on Ray workers (their own device:
    CPU unless they see a GPU), to the same pairs as in one process. With --flame, FLAME's database
    (firewarp.fire.flame): the waypoints and the occupied local grids the robot's body touches."""
    from dataclasses import replace

    from tqdm import tqdm

    from ..robot import RobotModel
    from ..fire.database import DatabaseFormatError, FireDatabase
    from ..fire.flame import is_flame_database
    from ..fire.mining import MiningConfig, add_experiences, config_dict, mine_pairs
    from ..parallel import WorkerError, throughput_lines

    if out.exists() and out.is_dir():
        raise _fail(f"--out {out} is a directory")
    if out.exists() and not (append or overwrite):
        raise _fail(f"{out} exists; pass --append to add experiences or --overwrite to replace it")
    if append and overwrite:
        raise _fail("--append and --overwrite exclude each other")
    if flame:
        fire_only = [name for name, value in (("--pair-problems", pair_problems), ("--near-draws", near_draws),
                                              ("--target-samples", target_samples), ("--sigma2", sigma2),
                                              ("--draw-sigma", draw_sigma), ("--path-step", path_step),
                                              ("--neighbourhood", neighbourhood), ("--ray", ray_address))
                     if value is not None]
        if fire_only:
            raise _fail(f"{', '.join(fire_only)} {'is' if len(fire_only) == 1 else 'are'} for FIRE's database; "
                        f"--flame mines no pairs and draws no TARGET")
    hold_exclusive(out)  # until it is saved: a second mine into --out is refused
    robot = RobotModel.fetch()
    t0 = time.perf_counter()
    problems, paths = _read_solved(directories, paths_files, out, "database", robot, note_unsolved=True)
    # (before Alg. 1, so that a cluster that cannot be reached is named at once; --append mines no pairs)
    executor = make_executor(ray_address, None) if ray_address and not append else None
    existing = None
    if append and out.exists():
        try:
            existing = FireDatabase.load(out)
        except (DatabaseFormatError, FileNotFoundError) as exc:
            raise _fail(str(exc)) from None
        if flame and not is_flame_database(existing):
            raise _fail(f"{out} is a FIRE database (Alg. 1 of the projections); --flame appends to FLAME's only")
        if not flame and is_flame_database(existing):
            raise _fail(f"{out} is a FLAME database; pass --flame to append to it")
    if flame:
        _mine_flame(directories, out, existing, problems, paths, robot, seed, backend, device, progress)
        return

    cfg = MiningConfig(seed=seed, pair_problems=pair_problems)
    if near_draws is not None:
        cfg = replace(cfg, near_draws=near_draws)
    if target_samples is not None:
        cfg = replace(cfg, target_samples=target_samples)
    for name, value in (("sigma2", sigma2), ("draw_sigma", draw_sigma), ("path_step", path_step),
                        ("neighbourhood", neighbourhood)):
        if value is not None:
            cfg = replace(cfg, **{name: value})
    if existing is not None:
        db = existing
        old = db.meta.get("mining")
        if old:  # keep the database's Alg. 1 settings
            cfg = replace(MiningConfig.from_dict(old), seed=seed)
    else:
        db = FireDatabase(dof=robot.dof, num_projections=len(robot.projection_links),
                          side=cfg.side_voxels * 0.02)
    bar = tqdm(total=len(problems), desc="experiences", unit="problem", disable=not _progress_enabled(progress),
               file=sys.stderr)
    counts = {"entries": 0, "skipped": 0, "samples": 0, "path_samples": 0}

    def tick(event):
        if "skipped" in event:
            counts["skipped"] += 1
        else:
            for key in ("entries", "samples", "path_samples"):
                counts[key] += event[key]
        bar.set_postfix(entries=counts["entries"], refresh=False)
        bar.update(1)

    before = db.num_problems
    try:
        scenes = add_experiences(db, problems, paths, robot, cfg, backend=backend, device=device, progress=tick)
    finally:
        bar.close()
    t_db = time.perf_counter() - t0
    click.echo(f"Alg. 1: {db.num_problems - before} problem(s) added ({counts['skipped']} already in the database), "
               f"{counts['samples']} critical + {counts['path_samples']} mining-only path samples, {counts['entries']} "
               f"entries, {t_db:.1f} s", err=True)
    db.meta["mining"] = config_dict(cfg)
    _add_sources(db, directories)

    if not append and (pair_problems is None or pair_problems > 0):
        n_pair = db.num_problems if pair_problems is None else min(pair_problems, db.num_problems)
        pbar = tqdm(total=cfg.near_draws if executor is None else None, desc=f"pairs ({n_pair} problems)",
                    unit="draw" if executor is None else "partition", disable=not _progress_enabled(progress),
                    file=sys.stderr)

        def draw(stage, k, n):  # ("draws", round, similar so far) or ("partitions", done, partitions)
            if stage == "draws":
                pbar.set_postfix(similar=n, refresh=False)
            else:
                pbar.total = n
            pbar.update(k - pbar.n)

        missing_scenes = [r for r in range(n_pair) if r not in scenes]
        if missing_scenes:
            raise _fail("internal error: pair mining needs the workspaces of all pair problems")
        try:
            if executor is not None and click.get_current_context().get_parameter_source("device").name == "DEFAULT":
                device = None  # (each Ray worker its own default)
            stats = mine_pairs(db, scenes, robot, cfg, backend=backend, device=device, progress=draw,
                               executor=executor)
        except WorkerError as exc:
            raise _fail(str(exc)) from None
        finally:
            pbar.close()
        t_pairs = time.perf_counter() - t0 - t_db
        click.echo(f"Alg. 2 on {stats.device}: {stats.lattice_candidates} lattice candidates -> "
                   f"{stats.candidates} within 10 sigma^2 -> {stats.similar_entry_pairs} VALID entry pairs -> "
                   f"{stats.similar} similar primitive pairs ({stats.similar_cross_problem} of two problems; "
                   f"{stats.primitives} primitives), {stats.dissimilar} dissimilar; {t_pairs:.1f} s "
                   f"({stats.candidates_per_s:.0f} candidates/s, {stats.edge_checks_per_s:.0f} VALID "
                   f"edge checks/s)", err=True)
        if executor is not None:
            click.echo(f"Alg. 2's VALID checks in {stats.partitions} partition(s) by problem:", err=True)
            for line in throughput_lines(stats.workers, "partition"):
                click.echo(f"  {line}", err=True)
    elif append:
        click.echo("pairs kept as they were (an appended database needs no retraining)", err=True)
    db.save(out)
    click.echo("\n".join(db.info_lines()))


def _mine_flame(directories, out: Path, existing, problems, paths, robot, seed: int, backend: str, device,
                progress) -> None:
    """`mine --flame`: FLAME's Alg. 1 (`fire.flame`) into `out`, a new database or `existing` (--append)."""
    from dataclasses import replace

    from tqdm import tqdm

    from ..fire.flame import FlameConfig, add_flame_experiences, new_flame_database

    if existing is not None:  # keep the database's settings
        db, cfg = existing, replace(FlameConfig.from_meta(existing.meta["flame"]), seed=seed)
    else:
        db, cfg = new_flame_database(robot), FlameConfig(seed=seed)
    t0 = time.perf_counter()
    bar = tqdm(total=len(problems), desc="FLAME experiences", unit="problem", disable=not _progress_enabled(progress),
               file=sys.stderr)
    counts = {"entries": 0, "skipped": 0, "samples": 0}

    def tick(event):
        if "skipped" in event:
            counts["skipped"] += 1
        else:
            counts["entries"] += event["entries"]
            counts["samples"] += event["samples"]
        bar.set_postfix(entries=counts["entries"], refresh=False)
        bar.update(1)

    try:
        added = add_flame_experiences(db, problems, paths, robot, cfg, backend=backend, device=device, progress=tick)
    except ValueError as exc:
        raise _fail(str(exc)) from None
    finally:
        bar.close()
    click.echo(f"FLAME's Alg. 1: {added} problem(s) added ({counts['skipped']} already in the database), "
               f"{counts['samples']} critical samples, {counts['entries']} entries (a waypoint and an occupied local "
               f"grid its body touches), {time.perf_counter() - t0:.1f} s", err=True)
    _add_sources(db, directories)
    db.save(out)
    click.echo("\n".join(db.info_lines()))


def _add_sources(db, directories) -> None:
    """Record the problem directories a database was mined from (each once, in order)."""
    sources = db.meta.setdefault("sources", [])
    for directory in directories:
        if str(directory.resolve()) not in sources:
            sources.append(str(directory.resolve()))


def _read_solved(directories, paths_files, out: Path, what: str, robot, note_unsolved: bool = False):
    """The solved problems of `directories` (each with its paths file: `paths_files` in order, or
    DIRECTORY/paths.jsonl), each directory's by id, in directory order -> (problems, paths); a bad
    input exits with one line naming it. `note_unsolved` prints which problems give no path."""
    from ..datasets.mbm import ProblemFormatError, list_problems, load_problem
    from ..fire.mining import read_paths, record_path

    if paths_files and len(paths_files) != len(directories):
        raise _fail(f"--paths names {len(paths_files)} file(s) for {len(directories)} director"
                    f"{'y' if len(directories) == 1 else 'ies'}: give one per DIRECTORY, in order, or none")
    problems, paths = [], []
    for i, directory in enumerate(directories):
        paths_file = paths_files[i] if paths_files else directory / "paths.jsonl"
        if not directory.is_dir():
            raise _fail(f"problem directory {directory} does not exist")
        if not paths_file.is_file():
            raise _fail(f"paths file {paths_file} does not exist (solve the problems first: firewarp solve)")
        if out.resolve() == paths_file.resolve():
            raise _fail(f"--out {out} is the paths file; name another file for the {what}")
        try:
            files = {f.id: f for f in list_problems(directory)}
            records = sorted(read_paths(paths_file), key=lambda r: int(r["problem"]))
        except (FileNotFoundError, ValueError) as exc:
            raise _fail(str(exc)) from None
        if note_unsolved:
            skipped = _unsolved_note(paths_file, {int(r["problem"]) for r in records})
            if skipped:
                click.echo(skipped, err=True)
        missing = sorted({int(r["problem"]) for r in records} - set(files))
        if missing:
            raise _fail(f"{paths_file} has paths of problem(s) {missing[:10]}{' ...' if len(missing) > 10 else ''} "
                        f"that {directory} does not hold")
        for rec in records:
            try:
                problems.append(load_problem(files[int(rec["problem"])], robot))
                paths.append(record_path(rec, robot))
            except (ProblemFormatError, ValueError) as exc:
                raise _fail(f"{directory} problem {rec['problem']}: {exc}") from None
    if not problems:
        raise _fail("no solved paths (status exact_solution) to learn from")
    return problems, paths


def _unsolved_note(paths_file: Path, kept: set[int]) -> str | None:
    """One line on the problems of `paths_file` that give no experience (their latest record is not
    a solved path that solve's re-check found valid), counted by why; None when there are none."""
    from collections import Counter

    from ..jsonl import read_jsonl

    latest = {}
    for rec in read_jsonl(paths_file, ("problem", "status"), "solved-path records")[0]:
        latest[int(rec["problem"])] = rec
    why = Counter()
    for pid, rec in latest.items():
        if pid in kept:
            continue
        if rec["status"] != "exact_solution":
            why[str(rec["status"])] += 1
        elif not rec.get("path"):
            why["no path"] += 1
        else:
            why["failed solve's re-check"] += 1
    if not why:
        return None
    reasons = ", ".join(f"{n} {w}" for w, n in sorted(why.items(), key=lambda kv: (-kv[1], kv[0])))
    return (f"skipping {sum(why.values())} problem(s) of {paths_file} without a valid solved path ({reasons}); "
            f"Alg. 1 learns from valid paths only")


@click.command("train")
@click.argument("db_path", metavar="DB", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Model file (checkpointed every epoch; an unfinished one is resumed).")
@click.option("--epochs", type=click.IntRange(min=1), default=200, show_default=True)
@click.option("--batch-size", type=click.IntRange(min=1), default=256, show_default=True)
@click.option("--lr", type=FiniteFloatRange(min=0, min_open=True), default=1e-3, show_default=True)
@click.option("--val-fraction", type=FiniteFloatRange(0, 1, max_open=True), default=0.1, show_default=True)
@click.option("--max-pairs", type=click.IntRange(min=1), default=None,
              help="Use at most this many similar (and as many dissimilar) pairs.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True,
              help="torch CPU threads (one is fastest for this small network).")
@click.option("--overwrite", is_flag=True, help="Start afresh instead of resuming --out.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: on a terminal).")
def train(db_path: Path, out: Path, epochs: int, batch_size: int, lr: float, val_fraction: float, max_pairs,
          seed: int, threads, overwrite: bool, progress) -> None:
    """Train FIRE's Siamese encoder on the database's pairs (contrastive loss, d_m = 0.5)."""
    from ..fire.database import DatabaseFormatError, FireDatabase
    from ..fire.train import TrainConfig, TrainingError
    from ..fire.train import train as run_training

    if out.resolve() == db_path.resolve():
        raise _fail(f"--out {out} is the input database; name another file for the model")
    try:
        db = FireDatabase.load(db_path)
    except (DatabaseFormatError, FileNotFoundError) as exc:
        raise _fail(str(exc)) from None
    if out.exists() and out.is_dir():
        raise _fail(f"--out {out} is a directory")
    cfg = TrainConfig(epochs=epochs, batch_size=batch_size, lr=lr, val_fraction=val_fraction, max_pairs=max_pairs,
                      seed=seed)
    t0 = time.perf_counter()
    try:
        metrics = run_training(db, out, cfg, progress=_progress_enabled(progress),
                               log=lambda m: click.echo(m, err=True), threads=threads,
                               resume=not overwrite)  # (--overwrite: the old file is replaced at the first epoch)
    except TrainingError as exc:
        raise _fail(str(exc)) from None
    click.echo(f"trained {metrics.get('epoch', 0)} epochs in {time.perf_counter() - t0:.1f} s -> {out}")
    click.echo(f"final train loss {metrics['train_loss']:.4f}, validation loss {metrics['val_loss']:.4f}")
    click.echo(f"held-out similar pairs within R ({cfg.radius:g}): {metrics['val_similar_within_R']:.3f}; "
               f"dissimilar beyond R: {metrics['val_dissimilar_beyond_R']:.3f}")


@click.command("train-mpnet", short_help="Train MPNet-SMP's encoder and planning network on solved paths.")
@click.argument("directories", metavar="DIRECTORY...", nargs=-1, required=True,
                type=click.Path(path_type=Path, file_okay=False))
@click.option("--out", required=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Model file (checkpointed every epoch; an unfinished one is resumed).")
@click.option("--paths", "paths_files", multiple=True, type=click.Path(path_type=Path, dir_okay=False),
              help="Solved paths (JSON Lines from 'firewarp solve'), one per DIRECTORY in order. "
                   "Default: DIRECTORY/paths.jsonl.")
@click.option("--epochs", type=click.IntRange(min=1), default=100, show_default=True)
@click.option("--batch-problems", type=click.IntRange(min=1), default=16, show_default=True,
              help="Problems per batch (all their waypoint pairs).")
@click.option("--lr", type=FiniteFloatRange(min=0, min_open=True), default=1e-3, show_default=True)
@click.option("--val-fraction", type=FiniteFloatRange(0, 1, max_open=True), default=0.1, show_default=True,
              help="Problems held out for the validation loss.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True, help="torch CPU threads.")
@click.option("--device", "torch_device", default="cpu", show_default=True,
              help="torch device of the training (cpu, cuda, cuda:N); queries run in numpy either way.")
@click.option("--overwrite", is_flag=True, help="Start afresh instead of resuming --out.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: on a terminal).")
def train_mpnet(directories, out: Path, paths_files, epochs: int, batch_problems: int, lr: float, val_fraction: float,
                seed: int, threads: int, torch_device: str, overwrite: bool, progress) -> None:
    """Train MPNet-SMP (firewarp.fire.mpnet) by imitation on the solved paths of DIRECTORY's problems.

    Each solved path's consecutive waypoints, in both directions, are (workspace, x_t, x_goal) ->
    x_{t+1} examples; --sampler mpnet --model OUT then samples along the predicted path."""
    from ..fire.mpnet import MpnetTrainConfig, MpnetTrainingError, build_path_data, train_mpnet as run_training
    from ..robot import RobotModel

    if out.exists() and out.is_dir():
        raise _fail(f"--out {out} is a directory")
    robot = RobotModel.fetch()
    t0 = time.perf_counter()
    problems, paths = _read_solved(directories, paths_files, out, "model", robot)
    cfg = MpnetTrainConfig(epochs=epochs, batch_problems=batch_problems, lr=lr, val_fraction=val_fraction, seed=seed)
    data = build_path_data(problems, paths, robot, cfg.model)
    t_data = time.perf_counter() - t0
    try:
        metrics = run_training(data, out, robot, cfg, resume=not overwrite, progress=_progress_enabled(progress),
                               log=lambda m: click.echo(m, err=True), threads=threads, device=torch_device)
    except (MpnetTrainingError, ValueError, RuntimeError) as exc:
        raise _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
    click.echo(f"MPNet: {metrics['problems']} problems, {metrics['pairs']} waypoint pairs (both directions), "
               f"{metrics['parameters']} parameters; inputs read in {t_data:.1f} s")
    click.echo(f"trained {metrics.get('epoch', 0)} epochs in {metrics.get('train_s', 0.0):.1f} s of training "
               f"({time.perf_counter() - t0:.1f} s in all) on {torch_device} -> {out}")
    click.echo(f"final train loss {metrics['train_loss']:.4f}, validation loss {metrics['val_loss']:.4f} "
               f"(mean squared error of the next waypoint, joints scaled to [-1, 1])")


@click.group("db")
def db() -> None:
    """Inspect FIRE experience databases."""


@db.command("info")
@click.argument("db_path", metavar="DB", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Counts as one JSON object.")
def info(db_path: Path, as_json: bool) -> None:
    """Print a database's counts (problems, samples, entries, pairs) and settings."""
    from ..fire.database import DatabaseFormatError, FireDatabase

    try:
        database = FireDatabase.load(db_path)
    except (DatabaseFormatError, FileNotFoundError) as exc:
        raise _fail(str(exc)) from None
    if as_json:
        click.echo(json.dumps({"problems": database.num_problems, "samples": int(len(database.samples)),
                               "entries": database.num_entries, "similar": int(len(database.similar)),
                               "dissimilar": int(len(database.dissimilar)),
                               "pair_problems": int(len(database.pair_problems)),
                               "version": database.meta.get("version")}))
    else:
        click.echo("\n".join(database.info_lines()))
