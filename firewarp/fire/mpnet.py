"""MPNet-SMP, the paper's neural baseline (Qureshi et al., "Motion Planning Networks", IEEE T-RO 2020),
as firewarp builds it: an environment encoder and a planning network trained by imitation on solved
paths, used as a sampler (samples along the network's predicted path, mixed with uniform ones).

Inputs. The workspace is the problem's occupancy grid as the planner's checker holds it
(`Checker.packed_occupancy`: the scene's 2 cm voxels in 4^3 blocks, from primitives or from a sensed
cloud alike): each occupied 8 cm block is one point (its centre, scaled to [-1, 1] over the robot's
workspace box, and the fraction of its 64 voxels that are occupied). The set is brought to a fixed
size N (`MpnetConfig.points`): more blocks are subsampled at evenly spaced ranks of their lattice
order, fewer are repeated cyclically (a repeated point changes nothing under max-pooling).
Joint values are scaled to [-1, 1] by the robot's joint limits.

Layers (defaults). Enet, PointNet-style (MPNet's Enet is a contractive autoencoder over a flattened
cloud; a shared per-point MLP with max-pooling is used here because the number of occupied blocks
varies): per point 4 -> 64 -> 128 (PReLU), max over points, -> 32 (linear): z_env.
Pnet (as MPNet's DMLP: linear layers with PReLU, Dropout(0.5) after each hidden one but the last):
[z_env (32), x_t (8), x_goal (8)] -> 512 -> 256 -> 128 -> 64 -> 8 = x_{t+1}. 210,862
parameters. Enet and Pnet are trained together end to end (MPNet's T-RO variant) on the mean squared
error of the next waypoint (scaled joints) over every consecutive waypoint pair of every solved path,
in both directions (a path reversed is a path from the goal: the bidirectional rollout asks for
both). Deterministic for a seed; checkpointed atomically after every epoch and resumable.

Query (`InferenceMpnet`, numpy float32, no torch per query; dropout off, so the prediction is
deterministic): MPNet's bidirectional rollout from start and goal (`predict_path`): the two ends take
turns, each stepping towards the other end (Pnet(z, x_a, x_b)), until they lie within the
connection distance (the 90th percentile of the training paths' step lengths, stored in the model)
and the straight segment between them is collision-free, or `steps` predictions are made. The
predicted path (the start's branch, then the goal's reversed) starts and ends exactly at the start
and goal. What is not done (simplifications of MPNet's planner, which this sampler does not need):
no lazy vertex contraction and no replanning of colliding segments; predictions are clipped to the
joint limits. The sampler (`MpnetRetriever`, `--sampler mpnet`) is the GMM (sigma^2, lambda as the
other samplers) over the path's waypoints and points interpolated between them every <= 0.2
(joint-space distance), uniform otherwise; its prediction time counts as retrieval time.
"""

from __future__ import annotations

import hashlib
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from .primitives import ObjectCache
from .results import RetrievalStats
from .train import resume_from

FORMAT = "firewarp-mpnet-model"
INTERPOLATION_STEP = 0.2  # GMM centres every <= this along the predicted path (joint space)
DEFAULT_STEPS = 50  # predictions per rollout (both ends together)
POINT_FEATURES = 4  # block centre (3, scaled) and occupied fraction


@dataclass(frozen=True)
class MpnetConfig:
    dof: int = 8
    points: int = 512  # N: occupied blocks fed to the encoder
    point_hidden: tuple = (64, 128)  # Enet's shared per-point layers
    latent: int = 32  # z_env
    hidden: tuple = (512, 256, 128, 64)  # Pnet's layers
    dropout: float = 0.5  # after every Pnet layer but the last hidden one (as MPNet)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["point_hidden"], d["hidden"] = list(self.point_hidden), list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "MpnetConfig":
        data = {k: v for k, v in data.items() if k in cls.__dataclass_fields__}
        for key in ("point_hidden", "hidden"):
            if key in data:
                data[key] = tuple(int(v) for v in data[key])
        return cls(**data)


class Mpnet(nn.Module):
    """Enet (per-point MLP, max-pool, linear) and Pnet (MLP with PReLU and dropout) in one module."""

    def __init__(self, config: MpnetConfig = MpnetConfig()):
        super().__init__()
        self.config = c = config
        layers, width = [], POINT_FEATURES
        for h in c.point_hidden:
            layers += [nn.Linear(width, h), nn.PReLU()]
            width = h
        self.point_mlp = nn.Sequential(*layers)
        self.env_out = nn.Linear(width, c.latent)
        layers, width = [], c.latent + 2 * c.dof
        for i, h in enumerate(c.hidden):
            layers += [nn.Linear(width, h), nn.PReLU()]
            if i < len(c.hidden) - 1 and c.dropout > 0:
                layers.append(nn.Dropout(c.dropout))
            width = h
        layers.append(nn.Linear(width, c.dof))
        self.pnet = nn.Sequential(*layers)
        # Joint scaling to [-1, 1] (the robot's limits) and the workspace box of the points.
        self.register_buffer("joint_mid", torch.zeros(c.dof))
        self.register_buffer("joint_half", torch.ones(c.dof))
        self.register_buffer("box_mid", torch.zeros(3))
        self.register_buffer("box_half", torch.ones(3))

    def set_scaling(self, robot, grid) -> None:
        lower, upper = np.asarray(robot.lower, np.float64), np.asarray(robot.upper, np.float64)
        self.joint_mid.copy_(torch.as_tensor((lower + upper) / 2, dtype=torch.float32))
        self.joint_half.copy_(torch.as_tensor(np.maximum((upper - lower) / 2, 1e-3), dtype=torch.float32))
        lo = np.asarray(grid.origin, np.float64)
        hi = lo + np.asarray(grid.shape, np.float64) * grid.size
        self.box_mid.copy_(torch.as_tensor((lo + hi) / 2, dtype=torch.float32))
        self.box_half.copy_(torch.as_tensor((hi - lo) / 2, dtype=torch.float32))

    def encode(self, points: torch.Tensor) -> torch.Tensor:
        """(B, N, 4) workspace points (scaled) -> (B, latent)."""
        return self.env_out(self.point_mlp(points).amax(dim=1))

    def step(self, z: torch.Tensor, x: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Scaled joints: (B, latent), (B, D), (B, D) -> (B, D) the next waypoint."""
        return self.pnet(torch.cat([z, x, target], dim=1))

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


# ------------------------------------------------------------------------------------------ inputs
def workspace_points(occupancy, n: int) -> np.ndarray:
    """(n, 4) float64: centre (world, metres) and occupied fraction of n of the occupied 4^3 blocks of a
    `PackedOccupancy` (all of them, subsampled at evenly spaced ranks or repeated cyclically); zeros
    for an empty workspace."""
    keys, codes = np.asarray(occupancy.keys, np.int64), np.asarray(occupancy.codes, np.uint64)
    out = np.zeros((n, POINT_FEATURES), np.float64)
    g = len(keys)
    if g == 0:
        return out
    pick = (np.arange(n) * g) // n if g > n else np.arange(n) % g
    size = float(occupancy.grid.size)
    out[:, :3] = (keys[pick] * 4 + 2) * size  # block g spans world voxels keys * 4 + [0, 4)
    bits = np.unpackbits(codes[pick].view(np.uint8).reshape(-1, 8), axis=1)
    out[:, 3] = bits.sum(1) / 64.0
    return out


def scale_points(points: np.ndarray, box_mid, box_half) -> np.ndarray:
    """World centres -> [-1, 1] over the workspace box (the fraction column unchanged)."""
    points = np.array(points, np.float64, copy=True)
    points[..., :3] = (points[..., :3] - np.asarray(box_mid)) / np.asarray(box_half)
    return points


@dataclass
class PathData:
    """The training set: per problem its workspace points (P, N, 4, world) and its path's waypoint pairs."""

    points: np.ndarray  # (P, N, 4)
    problem: np.ndarray  # (M,) problem row of each pair
    x: np.ndarray  # (M, D) x_t
    target: np.ndarray  # (M, D) the path's other end (x_goal; x_start for reversed paths)
    next: np.ndarray  # (M, D) x_{t+1}
    ids: list = field(default_factory=list)  # problem ids, by row

    @property
    def num_problems(self) -> int:
        return len(self.points)

    def digest(self) -> str:
        h = hashlib.sha256()
        for a in (self.points, self.problem, self.x, self.target, self.next):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()[:16]

    def step_lengths(self) -> np.ndarray:
        return np.linalg.norm(self.next - self.x, axis=1)


def path_pairs(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x_t, target, x_{t+1}) rows of a path, forwards (target: its last waypoint) and reversed (its first)."""
    path = np.asarray(path, np.float64)
    fwd = (path[:-1], np.repeat(path[-1:], len(path) - 1, 0), path[1:])
    rev = (path[:0:-1], np.repeat(path[:1], len(path) - 1, 0), path[-2::-1])
    return tuple(np.concatenate([f, r]) for f, r in zip(fwd, rev))


def build_path_data(problems, paths, robot, config: MpnetConfig = MpnetConfig()) -> PathData:
    """The training set of (problem, solved path) pairs; workspaces from the geometric scenes (as the
    other experience)."""
    from ..scene import PackedOccupancy, VoxelGrid, workspace_bounds

    grid = VoxelGrid.covering(*workspace_bounds(robot))
    points, rows, xs, ts, ns, ids = [], [], [], [], [], []
    for row, (problem, path) in enumerate(zip(problems, paths)):
        occupancy = PackedOccupancy.from_scene(problem.scene, grid)
        points.append(workspace_points(occupancy, config.points))
        x, t, nxt = path_pairs(path)
        xs.append(x), ts.append(t), ns.append(nxt)
        rows.append(np.full(len(x), row, np.int64))
        ids.append(int(problem.id))
    d = config.dof
    cat = (lambda a: np.concatenate(a) if a else np.zeros((0, d)))  # noqa: E731
    return PathData(points=np.stack(points) if points else np.zeros((0, config.points, POINT_FEATURES)),
                    problem=np.concatenate(rows) if rows else np.zeros(0, np.int64), x=cat(xs), target=cat(ts),
                    next=cat(ns), ids=ids)


# -------------------------------------------------------------------------------------- training
@dataclass(frozen=True)
class MpnetTrainConfig:
    epochs: int = 100
    batch_problems: int = 16  # problems per batch (their workspaces encoded once, all their pairs)
    lr: float = 1e-3
    weight_decay: float = 0.0
    val_fraction: float = 0.1  # problems held out
    seed: int = 0
    model: MpnetConfig = field(default_factory=MpnetConfig)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["model"] = self.model.to_dict()
        return d


class MpnetTrainingError(RuntimeError):
    pass


class MpnetFormatError(ValueError):
    """A file that is not a readable MPNet checkpoint."""


def save_mpnet(path, model: Mpnet, extra: dict | None = None) -> None:
    """Write the checkpoint atomically (`jsonl.atomic_write`): an interrupted save keeps the old one."""
    from ..jsonl import atomic_write

    payload = {"format": FORMAT, "version": 1, "config": model.config.to_dict(), "state_dict": model.state_dict(),
               **(extra or {})}
    with atomic_write(path) as fh:
        torch.save(payload, fh)


def read_mpnet_checkpoint(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"MPNet model {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch reports a damaged file in many ways
        raise MpnetFormatError(f"{path}: not a readable MPNet model ({type(exc).__name__})") from None
    if isinstance(payload, dict) and payload.get("format") == "firewarp-fire-model":
        raise MpnetFormatError(f"{path} is a FIRE encoder ('firewarp train'), not an MPNet model "
                               "('firewarp train-mpnet')")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise MpnetFormatError(f"{path}: not an MPNet model ('firewarp train-mpnet' writes one)")
    return payload


def load_mpnet(path) -> tuple[Mpnet, dict]:
    payload = read_mpnet_checkpoint(path)
    try:
        model = Mpnet(MpnetConfig.from_dict(payload["config"]))
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise MpnetFormatError(f"{path}: a damaged MPNet model ({type(exc).__name__}: {exc})") from None
    model.eval()
    return model, payload


def _split(n: int, cfg: MpnetTrainConfig) -> tuple[np.ndarray, np.ndarray]:
    perm = np.random.default_rng([cfg.seed, 1]).permutation(n)
    n_val = int(round(cfg.val_fraction * n)) if n > 1 else 0
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


def _tensors(data: PathData, model: Mpnet, device: str = "cpu") -> dict:
    f32 = lambda a: torch.as_tensor(np.asarray(a, np.float32), device=device)  # noqa: E731
    mid, half = model.joint_mid.cpu().numpy(), model.joint_half.cpu().numpy()
    scale = lambda q: f32((q - mid) / half)  # noqa: E731
    return {"points": f32(scale_points(data.points, model.box_mid.cpu().numpy(), model.box_half.cpu().numpy())),
            "x": scale(data.x), "target": scale(data.target), "next": scale(data.next)}


def _loss(model: Mpnet, t: dict, data: PathData, problems: np.ndarray, pair_rows: dict) -> tuple[torch.Tensor, int]:
    """Mean squared error (scaled joints) over every pair of these problems."""
    device = t["x"].device
    pairs = np.concatenate([pair_rows[p] for p in problems])
    z = model.encode(t["points"][torch.as_tensor(problems, device=device)])
    local = torch.as_tensor(np.searchsorted(problems, data.problem[pairs]), device=device)
    idx = torch.as_tensor(pairs, device=device)
    pred = model.step(z[local], t["x"][idx], t["target"][idx])
    return (pred - t["next"][idx]).pow(2).sum(1).mean(), len(pairs)


def train_mpnet(data: PathData, out, robot, cfg: MpnetTrainConfig = MpnetTrainConfig(), resume: bool = True,
                progress: bool = False, log: Callable[[str], None] = print, threads: int | None = 1,
                device: str = "cpu") -> dict:
    """Train (or resume) and return the final metrics; the model is written to `out` after every epoch.

    `device`: torch's (cpu, cuda, cuda:N); deterministic for a seed on the CPU (CUDA's kernels may not be).
    `threads`: torch CPU threads while training (restored afterwards)."""
    previous = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        return _train(data, Path(out), robot, cfg, resume, progress, log, device)
    finally:
        torch.set_num_threads(previous)


def _train(data: PathData, out: Path, robot, cfg: MpnetTrainConfig, resume: bool, progress: bool,
           log: Callable[[str], None], device: str = "cpu") -> dict:
    from tqdm import tqdm

    from ..scene import VoxelGrid, workspace_bounds

    if data.num_problems == 0 or len(data.x) == 0:
        raise MpnetTrainingError("no solved paths to learn from")
    if data.points.shape[1] != cfg.model.points or data.x.shape[1] != cfg.model.dof:
        raise MpnetTrainingError(f"the training set has {data.points.shape[1]} points and {data.x.shape[1]} joints; "
                                 f"the model wants {cfg.model.points} and {cfg.model.dof}")
    train_p, val_p = _split(data.num_problems, cfg)
    torch.manual_seed(cfg.seed)
    model = Mpnet(cfg.model)
    model.set_scaling(robot, VoxelGrid.covering(*workspace_bounds(robot)))
    model.to(device)
    optim = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    digest = data.digest()
    connect = float(np.quantile(data.step_lengths(), 0.9))
    start_epoch, history, elapsed = 0, [], 0.0
    if resume and out.exists():
        start_epoch, history, elapsed = resume_from(out, read_mpnet_checkpoint, MpnetFormatError, MpnetTrainingError,
                                                    cfg, ("data_digest", digest, "other paths"), model, optim, log)
    t = _tensors(data, model, device)
    order = np.argsort(data.problem, kind="stable")
    bounds = np.searchsorted(data.problem[order], np.arange(data.num_problems + 1))
    pair_rows = {p: order[bounds[p]:bounds[p + 1]] for p in range(data.num_problems)}
    log(f"MPNet parameters: {model.num_parameters()}; {data.num_problems} problems ({len(train_p)} train, "
        f"{len(val_p)} validation), {len(data.x)} waypoint pairs")
    bar = tqdm(total=cfg.epochs, initial=start_epoch, desc="train-mpnet", unit="epoch", disable=not progress,
               dynamic_ncols=True)
    metrics = history[-1] if history else {}
    try:
        for epoch in range(start_epoch, cfg.epochs):
            t0 = time.perf_counter()
            model.train()
            # dropout masks: seeded per (seed, epoch), so a resumed run draws the uninterrupted one's
            torch.manual_seed(int(np.random.default_rng([cfg.seed, 4, epoch]).integers(2**31)))
            shuffled = train_p[np.random.default_rng([cfg.seed, 2, epoch]).permutation(len(train_p))]
            total, count = 0.0, 0
            for s in range(0, len(shuffled), cfg.batch_problems):
                batch = np.sort(shuffled[s:s + cfg.batch_problems])
                loss, n = _loss(model, t, data, batch, pair_rows)
                optim.zero_grad(set_to_none=True)
                loss.backward()
                optim.step()
                total += float(loss.detach()) * n
                count += n
            model.eval()
            with torch.no_grad():
                val = float(_loss(model, t, data, val_p, pair_rows)[0]) if len(val_p) else float("nan")
            elapsed += time.perf_counter() - t0
            metrics = {"epoch": epoch + 1, "train_loss": total / max(count, 1), "val_loss": val, "train_s": elapsed}
            history.append(metrics)
            save_mpnet(out, model, {"train_config": cfg.to_dict(), "data_digest": digest, "epoch": epoch + 1,
                                    "optimizer": optim.state_dict(), "history": history, "train_s": elapsed,
                                    "connect_distance": connect, "problems": data.num_problems,
                                    "pairs": int(len(data.x))})
            bar.set_postfix(loss=f"{metrics['train_loss']:.4f}", val=f"{val:.4f}", refresh=False)
            bar.update(1)
    finally:
        bar.close()
    return {**metrics, "problems": data.num_problems, "pairs": int(len(data.x)), "parameters": model.num_parameters()}


# -------------------------------------------------------------------------------------- inference
def _prelu(h: np.ndarray, a: np.ndarray) -> np.ndarray:
    return np.where(h > 0, h, a * h)


class InferenceMpnet:
    """A trained `Mpnet` in numpy float32 (eval mode: no dropout), the same outputs without torch."""

    def __init__(self, model: Mpnet, connect_distance: float = np.inf):
        f32 = lambda t: np.ascontiguousarray(t.detach().numpy(), np.float32)  # noqa: E731

        def stack(seq):
            out, pending = [], None
            for m in seq:
                if isinstance(m, nn.Linear):
                    if pending is not None:
                        out.append((*pending, None))
                    pending = (f32(m.weight.t()), f32(m.bias))
                elif isinstance(m, nn.PReLU):
                    out.append((*pending, f32(m.weight)))
                    pending = None
            if pending is not None:
                out.append((*pending, None))
            return out

        self.config = model.config
        self.point_layers = stack(model.point_mlp)
        self.env_w, self.env_b = f32(model.env_out.weight.t()), f32(model.env_out.bias)
        self.layers = stack(model.pnet)
        self.joint_mid, self.joint_half = f32(model.joint_mid), f32(model.joint_half)
        self.box_mid, self.box_half = f32(model.box_mid), f32(model.box_half)
        self.connect_distance = float(connect_distance)

    @staticmethod
    def _mlp(h: np.ndarray, layers) -> np.ndarray:
        for w, b, a in layers:
            h = h @ w + b
            if a is not None:
                h = _prelu(h, a)
        return h

    def encode(self, points: np.ndarray) -> np.ndarray:
        """(N, 4) world points (`workspace_points`) -> (latent,)."""
        p = scale_points(points, self.box_mid, self.box_half).astype(np.float32)
        return (self._mlp(p, self.point_layers).max(axis=0) @ self.env_w + self.env_b).astype(np.float32)

    def step(self, z: np.ndarray, x: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Joint values (D,), (D,) -> the next waypoint (D,), float64, unclipped."""
        xs = (np.asarray(x, np.float32) - self.joint_mid) / self.joint_half
        ts = (np.asarray(target, np.float32) - self.joint_mid) / self.joint_half
        out = self._mlp(np.concatenate([z, xs, ts])[None].astype(np.float32), self.layers)[0]
        return (out * self.joint_half + self.joint_mid).astype(np.float64)

    def predict_path(self, checker, start, goal, steps: int = DEFAULT_STEPS, z: np.ndarray | None = None
                     ) -> tuple[np.ndarray, bool]:
        """MPNet's bidirectional rollout -> (waypoints (K, D) from start to goal, connected)."""
        start, goal = np.asarray(start, np.float64).ravel(), np.asarray(goal, np.float64).ravel()
        if z is None:
            z = self.encode(workspace_points(checker.packed_occupancy, self.config.points))
        lower, upper = checker.robot.lower, checker.robot.upper
        a, b = [start], [goal]

        def joined() -> bool:
            return (float(np.linalg.norm(a[-1] - b[-1])) <= self.connect_distance
                    and bool(checker.valid_edges(a[-1][None], b[-1][None])[0]))

        connected = joined()
        for i in range(int(steps)):
            if connected:
                break
            grow, other = (a, b) if i % 2 == 0 else (b, a)
            grow.append(np.clip(self.step(z, grow[-1], other[-1]), lower, upper))
            connected = joined()
        return np.stack(a + b[::-1]), connected


def predict_path(checker, start, goal, steps: int = DEFAULT_STEPS, model=None, model_path=None) -> np.ndarray:
    """The waypoints (K, D) MPNet predicts from start to goal in the checker's workspace (a trained
    `Mpnet`, an `InferenceMpnet` or a checkpoint file)."""
    if model is None:
        model = MpnetRetriever.from_file(model_path).inference
    elif isinstance(model, Mpnet):
        model = InferenceMpnet(model)
    return model.predict_path(checker, start, goal, steps)[0]


class MpnetRetriever:
    """`--sampler mpnet`: the predicted path's waypoints and points between them as the GMM's centres."""

    WORKSPACES = 16  # workspaces whose encoding is kept

    def __init__(self, model: Mpnet, payload: dict | None = None, steps: int = DEFAULT_STEPS,
                 step: float = INTERPOLATION_STEP):
        payload = payload or {}
        self.model = model
        self.inference = InferenceMpnet(model, payload.get("connect_distance", np.inf))
        self.steps, self.step = int(steps), float(step)
        self._workspaces = ObjectCache(self.WORKSPACES)
        self._lock = threading.Lock()

    @classmethod
    def from_file(cls, path, **kwargs) -> "MpnetRetriever":
        model, payload = load_mpnet(path)
        return cls(model, payload, **kwargs)

    def _encode(self, occupancy) -> np.ndarray:
        return self.inference.encode(workspace_points(occupancy, self.inference.config.points))

    def retrieve(self, checker, start, goal) -> tuple[np.ndarray, RetrievalStats]:
        from .mining import path_samples

        dof = self.inference.config.dof
        if checker.robot.dof != dof or np.size(start) != dof or np.size(goal) != dof:
            raise ValueError(f"the MPNet model plans {dof} joints; the robot has {checker.robot.dof}, start and "
                             f"goal {np.size(start)} and {np.size(goal)}")
        with self._lock:
            t0 = time.perf_counter()
            occupancy = checker.packed_occupancy
            t1 = time.perf_counter()
            z = self._workspaces.get(occupancy, self._encode)
            t2 = time.perf_counter()
            path, _ = self.inference.predict_path(checker, start, goal, self.steps, z=z)
            centres = path_samples(path, self.step)[0]
            t3 = time.perf_counter()
        stats = RetrievalStats(query_primitives=len(occupancy.keys), retrieved_entries=int(len(path)),
                               gmm_components=int(len(centres)), primitives_s=t1 - t0, embed_s=t2 - t1,
                               query_s=t3 - t2)
        return centres, stats
