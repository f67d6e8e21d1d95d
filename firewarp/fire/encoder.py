"""FIRE's Siamese encoder (seed paper Sec. IV-D, Fig. "Siamese network"): l -> z in R^8.

Conv3D over the 4x4x4 occupancy bits, ReLU, MaxPool; the pooled features are concatenated with
[v, x_target, x_proj] and passed through fully connected layers with ReLU to z (the last layer is
linear unless `output_relu`: the paper puts ReLU after every layer, but a ReLU output folds z into
the positive orthant, and a unit that dies there maps every primitive to the same coordinate, so the
contrastive loss can only push dissimilar pairs apart along the live ones; `output_relu=True` follows
the paper). About 3,600 parameters with the defaults (the paper: ~3,500).
The non-binary inputs are standardised with the training database's statistics, stored in the
model. Trained with the contrastive loss of Hadsell et al. in the paper's form:
    similar:    ||z_i - z_j||^2
    dissimilar: max(0, d_m - ||z_i - z_j||^2),   d_m = 0.5.
"""

from __future__ import annotations

import threading
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from .primitives import LW_SIDE_VOXELS, NUM_BITS, bits_code

MARGIN = 0.5  # d_m
RETRIEVAL_FRACTION = 0.2  # R = 0.2 d_m, on squared latent distance


@dataclass(frozen=True)
class EncoderConfig:
    dof: int = 8
    num_projections: int = 10
    conv_channels: int = 8
    conv_kernel: int = 3
    hidden: tuple = (32, 16)
    latent: int = 8
    output_relu: bool = False

    @property
    def aux_inputs(self) -> int:
        return 3 + self.dof + self.num_projections  # v, x_target, x_proj

    @property
    def num_inputs(self) -> int:
        return NUM_BITS + self.aux_inputs

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "EncoderConfig":
        data = {k: v for k, v in data.items() if k in cls.__dataclass_fields__}
        if "hidden" in data:
            data["hidden"] = tuple(data["hidden"])
        return cls(**data)


class FireEncoder(nn.Module):
    def __init__(self, config: EncoderConfig = EncoderConfig()):
        super().__init__()
        self.config = c = config
        s = LW_SIDE_VOXELS
        self.conv = nn.Conv3d(1, c.conv_channels, c.conv_kernel, padding=c.conv_kernel // 2)
        self.pool = nn.MaxPool3d(2)
        conv_out = c.conv_channels * (s // 2) ** 3
        layers, width = [], conv_out + c.aux_inputs
        for h in c.hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, c.latent))
        if c.output_relu:
            layers.append(nn.ReLU())
        self.head = nn.Sequential(*layers)
        # Standardisation of [v, x_target, x_proj] (set from the training database).
        self.register_buffer("aux_mean", torch.zeros(c.aux_inputs))
        self.register_buffer("aux_std", torch.ones(c.aux_inputs))

    def set_normalization(self, features: np.ndarray) -> None:
        aux = np.asarray(features, np.float64)[:, NUM_BITS:]
        self.aux_mean.copy_(torch.as_tensor(aux.mean(0), dtype=torch.float32))
        self.aux_std.copy_(torch.as_tensor(np.maximum(aux.std(0), 1e-3), dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = LW_SIDE_VOXELS
        aux = (x[:, NUM_BITS:] - self.aux_mean) / self.aux_std
        h = self.pool(torch.relu(self.conv(x[:, :NUM_BITS].reshape(-1, 1, s, s, s)))).flatten(1)
        return self.head(torch.cat([h, aux], dim=1))

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    @torch.no_grad()
    def embed(self, features: np.ndarray, batch: int = 65536) -> np.ndarray:
        """(N, F) features -> (N, latent) float32 embeddings (eval mode, no gradients)."""
        self.eval()
        out = [self(torch.as_tensor(np.asarray(features[s:s + batch], np.float32))).numpy()
               for s in range(0, len(features), batch)]
        return np.concatenate(out) if out else np.zeros((0, self.config.latent), np.float32)


class InferenceEncoder:
    """Inference copy of a trained `FireEncoder` in numpy float32 (the same outputs; no torch per query).

    The 3x3x3 convolution over a 4x4x4 grid is a fixed linear map, stored densely as (64, C * 64)
    with columns ordered (voxel within the 2x2x2 pooling window, channel, pooled cell) so that
    MaxPool is an elementwise max of 8 column blocks. The first fully connected layer is split by
    input, the standardisation folded into its weights and bias: the occupancy part (`code_part`,
    once per distinct code, kept across calls: workspaces share codes; the convolution runs in
    `kernels.latent.code_part_kernel`), the centre v, x_target and x_proj. `layers` (the rest: weights
    (in, out), bias) and `output_relu` complete the network.
    """

    CODE_CACHE = 1 << 16  # occupancy codes whose first-layer part is kept

    def __init__(self, model: FireEncoder):
        c = model.config
        s = LW_SIDE_VOXELS
        with torch.no_grad():
            basis = torch.eye(NUM_BITS).reshape(NUM_BITS, 1, s, s, s)
            dense = torch.nn.functional.conv3d(basis, model.conv.weight, None, padding=c.conv_kernel // 2)
            dense = dense.reshape(NUM_BITS, c.conv_channels, 2, 2, 2, 2, 2, 2).permute(0, 3, 5, 7, 1, 2, 4, 6)
            conv_w = dense.reshape(NUM_BITS, -1)
            conv_b = model.conv.bias.detach().repeat_interleave(8).repeat(8)
            linear = [m for m in model.head if isinstance(m, nn.Linear)]
            w1, b1 = linear[0].weight.detach().t(), linear[0].bias.detach()
            pooled = conv_w.shape[1] // 8
            w_aux = w1[pooled:] / model.aux_std[:, None]
            first_b = b1 - model.aux_mean @ w_aux
            layers = [(m.weight.detach().t(), m.bias.detach()) for m in linear[1:]]
        f32 = lambda t: np.ascontiguousarray(t.numpy(), np.float32)  # noqa: E731
        self.conv_w, self.conv_b = f32(conv_w), f32(conv_b)
        self.code_w, self.first_b = f32(w1[:pooled]), f32(first_b)
        aux = f32(w_aux)
        self.aux_w = aux  # rows [v (3), x_target (D), x_proj (P)]
        self.centre_w, self.target_w, self.proj_w = aux[:3], aux[3:3 + c.dof], aux[3 + c.dof:]
        self.layers = [(f32(w), f32(b)) for w, b in layers]
        self.output_relu, self.latent, self.units = c.output_relu, c.latent, len(self.first_b)
        self._codes: dict[int, int] = {}  # code -> its row of _code_rows (rows 0 .. len - 1 filled)
        self._code_rows = np.zeros((1024, self.units), np.float32)  # grown by doubling
        self._codes_lock = threading.Lock()
        self._kernel_model = None

    def _code_part(self, codes: np.ndarray) -> np.ndarray:
        """The occupancy part of distinct codes by `kernels.latent.code_part_kernel` (on the host, no
        BLAS threads: a few hundred new codes per workspace)."""
        from ..device import init_warp
        from ..kernels import latent

        wp = init_warp()
        if self._kernel_model is None:
            channels = self.conv_w.shape[1] // 64
            if channels > latent.MAX_CHANNELS or self.units > latent.MAX_UNITS:
                raise ValueError(f"FIRE's occupancy branch holds at most {latent.MAX_CHANNELS} channels and "
                                 f"{latent.MAX_UNITS} units; the model has {channels} and {self.units}")
            padded = -(-self.units // 8) * 8
            code_w = np.zeros((len(self.code_w), padded), np.float32)
            code_w[:, :self.units] = self.code_w
            self._kernel_model = [wp.array(self.conv_w, dtype=float, device="cpu"),
                                  wp.array(self.conv_b, dtype=float, device="cpu"),
                                  wp.array(code_w, dtype=float, device="cpu")]
        codes = np.ascontiguousarray(codes, np.uint64)
        if len(codes) == 0:
            return np.zeros((0, self.units), np.float32)
        out = wp.empty((len(codes), self._kernel_model[2].shape[1]), dtype=float, device="cpu")
        wp.launch(latent.code_part_kernel, dim=len(codes),
                  inputs=[*self._kernel_model, wp.array(codes, dtype=wp.uint64, device="cpu")], outputs=[out],
                  device="cpu")
        return out.numpy()[:, :self.units].copy()

    def code_part(self, codes) -> np.ndarray:
        """(N,) uint64 codes -> (N, units): the first layer's occupancy part, computed once per code
        (up to CODE_CACHE codes kept; beyond, the table starts afresh)."""
        codes = np.asarray(codes, np.uint64)
        distinct, inverse = np.unique(codes, return_inverse=True)
        keys = distinct.tolist()
        with self._codes_lock:
            get = self._codes.get
            index = np.fromiter((get(k, -1) for k in keys), np.int64, len(keys))
            missing = np.flatnonzero(index < 0)
            if len(missing):
                new = self._code_part(distinct[missing])
                if len(self._codes) + len(missing) > self.CODE_CACHE:
                    self._codes = {}
                    missing, new = np.arange(len(keys)), self._code_part(distinct)
                start = len(self._codes)
                if start + len(missing) > len(self._code_rows):
                    grown = np.zeros((max(2 * len(self._code_rows), start + len(missing)), self.units), np.float32)
                    grown[:start] = self._code_rows[:start]
                    self._code_rows = grown
                self._code_rows[start:start + len(missing)] = new
                index[missing] = start + np.arange(len(missing))
                self._codes.update(zip((keys[i] for i in missing), index[missing].tolist()))
            rows = self._code_rows[index]  # (under the lock: a reset refills the table in place)
        return rows[inverse.ravel()]

    def grid_part(self, codes, centres) -> np.ndarray:
        """(G, units): the first layer's value from each grid's code and centre v, bias included."""
        return self.code_part(codes) + np.asarray(centres, np.float32) @ self.centre_w + self.first_b

    def target_part(self, x_target) -> np.ndarray:
        """(T, units): the first layer's value from each x_target."""
        return np.asarray(x_target, np.float32) @ self.target_w

    def head(self, h: np.ndarray) -> np.ndarray:
        """The first layer's pre-activation (N, units) -> (N, latent)."""
        if self.layers or self.output_relu:
            h = np.maximum(h, 0.0)
        for i, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if i < len(self.layers) - 1 or self.output_relu:
                h = np.maximum(h, 0.0)
        return np.asarray(h, np.float32)

    def embed(self, features: np.ndarray) -> np.ndarray:
        """(N, 64 + aux) feature rows (`primitive_features`) -> (N, latent) float32."""
        features = np.asarray(features, np.float32)
        return self.embed_codes(bits_code(features[:, :NUM_BITS]), features[:, NUM_BITS:])

    def embed_codes(self, codes: np.ndarray, aux: np.ndarray) -> np.ndarray:
        """The same from (N,) uint64 occupancy codes and (N, aux) [v, x_target, x_proj] rows."""
        if len(codes) == 0:
            return np.zeros((0, self.latent), np.float32)
        distinct, inverse = np.unique(np.asarray(codes, np.uint64), return_inverse=True)
        h = np.asarray(aux, np.float32) @ self.aux_w + self._code_part(distinct)[inverse.ravel()] + self.first_b
        return self.head(h)


def contrastive_loss(z_i: torch.Tensor, z_j: torch.Tensor, similar: torch.Tensor,
                     margin: float = MARGIN) -> torch.Tensor:
    """Mean of ||z_i - z_j||^2 (similar) and max(0, d_m - ||z_i - z_j||^2) (dissimilar)."""
    d2 = (z_i - z_j).pow(2).sum(1)
    return torch.where(similar, d2, torch.clamp(margin - d2, min=0.0)).mean()


def save_model(path, model: FireEncoder, extra: dict | None = None) -> None:
    """Write the checkpoint atomically (`jsonl.atomic_write`): an interrupted save keeps the old one."""
    from ..jsonl import atomic_write

    payload = {"format": "firewarp-fire-model", "version": 1, "config": model.config.to_dict(),
               "state_dict": model.state_dict(), **(extra or {})}
    with atomic_write(path) as fh:
        torch.save(payload, fh)


class ModelFormatError(ValueError):
    """A file that is not a readable FIRE model checkpoint."""


def read_checkpoint(path) -> dict:
    """The payload `save_model` wrote, loaded with `weights_only` (tensors and plain data, no code)."""
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"FIRE model {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch reports a damaged file as RuntimeError, UnpicklingError, EOFError, ...
        raise ModelFormatError(f"{path}: not a readable FIRE model checkpoint ({type(exc).__name__}: "
                               f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not isinstance(payload, dict) or payload.get("format") != "firewarp-fire-model":
        raise ModelFormatError(f"{path}: not a FIRE model checkpoint")
    return payload


def load_model(path) -> tuple[FireEncoder, dict]:
    payload = read_checkpoint(path)
    try:
        model = FireEncoder(EncoderConfig.from_dict(payload["config"]))
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise ModelFormatError(f"{path}: a damaged FIRE model checkpoint ({type(exc).__name__}: {exc})") from None
    model.eval()
    return model, payload
