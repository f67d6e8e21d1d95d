"""Training FIRE's Siamese encoder on the database's similar / dissimilar pairs (Sec. IV-D).

Deterministic for a seed (initialisation, split and per-epoch shuffles are seeded by (seed, epoch)),
checkpointed atomically after every epoch into the output file and resumable from it: an
interrupted run continued with the same settings gives the same model as an uninterrupted one.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from .database import FireDatabase
from .encoder import (MARGIN, RETRIEVAL_FRACTION, EncoderConfig, FireEncoder, ModelFormatError, contrastive_loss,
                      read_checkpoint, save_model)


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 200
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 0.0
    margin: float = MARGIN  # d_m
    val_fraction: float = 0.1
    max_pairs: int | None = None  # cap on similar (and as many dissimilar) pairs; None: all
    seed: int = 0
    encoder: EncoderConfig = field(default_factory=EncoderConfig)

    @property
    def radius(self) -> float:
        """R = 0.2 d_m on squared latent distances."""
        return RETRIEVAL_FRACTION * self.margin

    def to_dict(self) -> dict:
        d = asdict(self)
        d["encoder"] = self.encoder.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "TrainConfig":
        data = {k: v for k, v in data.items() if k in cls.__dataclass_fields__}
        if "encoder" in data:
            data["encoder"] = EncoderConfig.from_dict(data["encoder"])
        return cls(**data)


class TrainingError(RuntimeError):
    pass


def training_pairs(db: FireDatabase, cfg: TrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) entry pairs and (N,) bool labels (True = similar), capped by `max_pairs`."""
    sim, dis = db.similar.astype(np.int64), db.dissimilar.astype(np.int64)
    if cfg.max_pairs is not None:
        rng = np.random.default_rng([cfg.seed, 3])
        if len(sim) > cfg.max_pairs:
            sim = sim[np.sort(rng.choice(len(sim), cfg.max_pairs, replace=False))]
        if len(dis) > cfg.max_pairs:
            dis = dis[np.sort(rng.choice(len(dis), cfg.max_pairs, replace=False))]
    pairs = np.concatenate([sim, dis]).reshape(-1, 2)
    labels = np.r_[np.ones(len(sim), bool), np.zeros(len(dis), bool)]
    return pairs, labels


def split(n: int, cfg: TrainConfig) -> tuple[np.ndarray, np.ndarray]:
    perm = np.random.default_rng([cfg.seed, 1]).permutation(n)
    n_val = int(round(cfg.val_fraction * n)) if n > 1 else 0
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


@torch.no_grad()
def evaluate(model: FireEncoder, features: torch.Tensor, pairs: np.ndarray, labels: np.ndarray,
             cfg: TrainConfig) -> dict:
    """Loss and the retrieval-radius agreement on held-out pairs."""
    if len(pairs) == 0:
        return {"loss": float("nan"), "similar_within_R": float("nan"), "dissimilar_beyond_R": float("nan")}
    model.eval()
    used, inverse = np.unique(pairs, return_inverse=True)
    inverse = torch.as_tensor(inverse.reshape(pairs.shape))
    z = model(features[torch.as_tensor(used)])
    zi, zj = z[inverse[:, 0]], z[inverse[:, 1]]
    d2 = (zi - zj).pow(2).sum(1).numpy()
    loss = float(contrastive_loss(zi, zj, torch.as_tensor(labels), cfg.margin))
    sim, dis = d2[labels], d2[~labels]
    return {"loss": loss,
            "similar_within_R": float(np.mean(sim < cfg.radius)) if len(sim) else float("nan"),
            "dissimilar_beyond_R": float(np.mean(dis >= cfg.radius)) if len(dis) else float("nan"),
            "similar_pairs": int(len(sim)), "dissimilar_pairs": int(len(dis))}


def train(db: FireDatabase, out: str | Path, cfg: TrainConfig = TrainConfig(), resume: bool = True,
          progress: bool = True, log: Callable[[str], None] = print, threads: int | None = 1) -> dict:
    """Train (or resume training) and return the final metrics; the model is written to `out`.

    `threads`: torch CPU threads while training (restored afterwards; None leaves torch's setting).
    One is fastest for this ~3,600-parameter network: hand-offs between threads cost more than the
    work, and results then do not depend on the machine's core count.
    """
    previous = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        return _train(db, Path(out), cfg, resume, progress, log)
    finally:
        torch.set_num_threads(previous)


def resume_from(out: Path, read, format_error, error, cfg, data: tuple[str, str, str], model, optim,
                log) -> tuple[int, list, float]:
    """Load the checkpoint `out` into model and optim -> (its epoch, history, seconds trained).

    `read(out)` gives its payload (raising `format_error`); it must have been trained with `cfg` (the
    epochs aside) on the data whose digest is data = (payload key, digest, what else it would be).
    Otherwise `error` says so in one line (the same rule for FIRE's encoder and MPNet).
    """
    try:
        payload = read(out)
    except format_error as exc:
        raise error(f"cannot resume: {exc}; pass --overwrite to start afresh") from None
    key, digest, other = data
    same = {k: v for k, v in (payload.get("train_config") or {}).items() if k != "epochs"} == \
        {k: v for k, v in cfg.to_dict().items() if k != "epochs"}
    if not same or payload.get(key) != digest:
        raise error(f"{out} was trained with other settings or {other}; pass --overwrite to start afresh")
    model.load_state_dict(payload["state_dict"])
    optim.load_state_dict(payload["optimizer"])
    start_epoch, history = int(payload["epoch"]), list(payload.get("history", []))
    if start_epoch < cfg.epochs:
        log(f"resuming {out} at epoch {start_epoch}/{cfg.epochs}")
    return start_epoch, history, float(payload.get("train_s", 0.0))


def _train(db: FireDatabase, out: Path, cfg: TrainConfig, resume: bool, progress: bool,
           log: Callable[[str], None]) -> dict:
    from tqdm import tqdm

    pairs, labels = training_pairs(db, cfg)
    if labels.sum() == 0 or (~labels).sum() == 0:
        raise TrainingError(f"the database has {int(labels.sum())} similar and {int((~labels).sum())} dissimilar "
                            "pairs; mine pairs first (firewarp mine)")
    train_idx, val_idx = split(len(pairs), cfg)
    features_np = db.entry_features()
    features = torch.as_tensor(features_np)
    torch.manual_seed(cfg.seed)
    model = FireEncoder(cfg.encoder)
    model.set_normalization(features_np[np.unique(pairs)])
    optim = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    digest = db.digest()
    start_epoch, history, elapsed = 0, [], 0.0
    if resume and out.exists():
        start_epoch, history, elapsed = resume_from(out, read_checkpoint, ModelFormatError, TrainingError, cfg,
                                                    ("db_digest", digest, "another database"), model, optim, log)
    log(f"encoder parameters: {model.num_parameters()}; pairs: {int(labels.sum())} similar, "
        f"{int((~labels).sum())} dissimilar; train {len(train_idx)}, validation {len(val_idx)}")

    val_pairs, val_labels = pairs[val_idx], labels[val_idx]
    bar = tqdm(total=cfg.epochs, initial=start_epoch, desc="train", unit="epoch", disable=not progress,
               dynamic_ncols=True)
    metrics = history[-1] if history else {}
    try:
        for epoch in range(start_epoch, cfg.epochs):
            t0 = time.perf_counter()
            model.train()
            order = train_idx[np.random.default_rng([cfg.seed, 2, epoch]).permutation(len(train_idx))]
            total, count = 0.0, 0
            for s in range(0, len(order), cfg.batch_size):
                batch = order[s:s + cfg.batch_size]
                p = torch.as_tensor(pairs[batch])
                z = model(features[torch.cat([p[:, 0], p[:, 1]])])
                loss = contrastive_loss(z[:len(batch)], z[len(batch):], torch.as_tensor(labels[batch]), cfg.margin)
                optim.zero_grad(set_to_none=True)
                loss.backward()
                optim.step()
                total += float(loss.detach()) * len(batch)
                count += len(batch)
            val = evaluate(model, features, val_pairs, val_labels, cfg)
            elapsed += time.perf_counter() - t0
            metrics = {"epoch": epoch + 1, "train_loss": total / max(count, 1),
                       **{f"val_{k}": v for k, v in val.items()}, "train_s": elapsed}
            history.append(metrics)
            save_model(out, model, {"train_config": cfg.to_dict(), "db_digest": digest, "epoch": epoch + 1,
                                    "optimizer": optim.state_dict(), "history": history, "train_s": elapsed,
                                    "radius": cfg.radius, "margin": cfg.margin})
            bar.set_postfix(loss=f"{metrics['train_loss']:.4f}", val=f"{val['loss']:.4f}",
                            sim=f"{val['similar_within_R']:.2f}", dis=f"{val['dissimilar_beyond_R']:.2f}",
                            refresh=False)
            bar.update(1)
    finally:
        bar.close()
    return metrics
