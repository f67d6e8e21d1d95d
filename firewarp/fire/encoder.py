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
        self._codes_lock = threading.RLock()
        self._reset()  # the kept occupancy parts: `code_rows`, `code_table`
        self._kernel_model = None
        self._staging = None  # `_code_part`'s kept buffers and launch
        self._rows_staging = None  # `code_rows`'s

    def _model_arrays(self) -> list:
        """The occupancy branch as `kernels.latent.code_part`'s arrays (made once): the convolution by
        nibble, its bias, the first layer's weights on the pooled cells (units padded to 8)."""
        from ..device import init_warp
        from ..kernels import latent

        if self._kernel_model is None:
            wp = init_warp()
            channels = self.conv_w.shape[1] // 64
            if channels > latent.MAX_CHANNELS or self.units > latent.MAX_UNITS:
                raise ValueError(f"FIRE's occupancy branch holds at most {latent.MAX_CHANNELS} channels and "
                                 f"{latent.MAX_UNITS} units; the model has {channels} and {self.units}")
            padded = -(-self.units // 8) * 8
            code_w = np.zeros((len(self.code_w), padded), np.float32)
            code_w[:, :self.units] = self.code_w
            nibbles = (np.arange(16)[:, None] >> np.arange(4)[None, :]) & 1  # (value, bit)
            by_nibble = np.einsum("vk,nkc->nvc", nibbles.astype(np.float32),
                                  self.conv_w.reshape(16, 4, -1)).reshape(256, -1)  # (row 16 n + v)
            self._kernel_model = [wp.array(np.ascontiguousarray(by_nibble, np.float32), dtype=float, device="cpu"),
                                  wp.array(self.conv_b, dtype=float, device="cpu"),
                                  wp.array(code_w, dtype=float, device="cpu")]
        return self._kernel_model

    def _code_part(self, codes: np.ndarray) -> np.ndarray:
        """The occupancy part of codes by `kernels.latent.code_part_kernel`, none of them kept (on the
        host, no BLAS threads)."""
        from ..device import RecordedLaunch, init_warp
        from ..kernels import latent

        wp = init_warp()
        model = self._model_arrays()
        codes = np.ascontiguousarray(codes, np.uint64).ravel()
        n = len(codes)
        if n == 0:
            return np.zeros((0, self.units), np.float32)
        with self._codes_lock:
            if self._staging is None or n > self._staging[0].shape[0]:
                capacity = max(n, 64, 2 * (self._staging[0].shape[0] if self._staging else 0))
                codes_in = wp.zeros(capacity, dtype=wp.uint64, device="cpu")
                out = wp.zeros((capacity, model[2].shape[1]), dtype=float, device="cpu")
                launch = RecordedLaunch(wp.launch(latent.code_part_kernel, dim=capacity,
                                                  inputs=[*model, codes_in], outputs=[out], device="cpu",
                                                  record_cmd=True), dim=capacity)
                self._staging = (codes_in.numpy(), out.numpy(), launch)
            codes_host, out_host, launch = self._staging
            codes_host[:n] = codes
            launch.resize(n)
            launch.launch()
            return out_host[:n, :self.units].copy()

    def code_rows(self, codes) -> tuple[np.ndarray, int]:
        """(N,) non-zero uint64 codes -> (their rows of `code_table` (N,) int32, the table's generation):
        the first layer's occupancy part is computed once per code and kept (up to CODE_CACHE codes; then
        the table starts afresh and `generation` grows, which makes rows handed out before stale).
        One launch of `kernels.latent.code_rows_kernel` (a hash table of the kept codes)."""
        codes = np.ascontiguousarray(codes, np.uint64).ravel()
        n = len(codes)
        if n and not codes.all():
            raise ValueError("occupancy codes of local grids are non-zero (an empty grid is no local grid)")
        with self._codes_lock:
            if n == 0:
                return np.zeros(0, np.int32), self.generation
            launch, codes_host, count_host, rows_host = self._rows_launch(n)
            codes_host[:n] = codes
            limit = min(self.CODE_CACHE, len(self._hash[3][0]) // 2)  # (the hash table at most half full)
            count_host[:] = n, limit
            _, filled_host = self._hash[3]
            for afresh in (False, True):
                if afresh:  # kept + new codes pass CODE_CACHE: with these codes alone
                    self._reset()
                self._reserve(min(int(filled_host[0]) + n, limit))
                filled_host[1] = 0
                launch.set(table_inout=self._table)  # (replaced when it grows)
                launch.launch()
                if not filled_host[1]:
                    return rows_host[:n].copy(), self.generation
            raise ValueError(f"more than {limit} distinct occupancy codes in one workspace (the encoder "
                             f"keeps at most that many)")

    @property
    def codes_lock(self):
        """Held while a caller's launch reads or adds to the kept codes (`kept_codes`)."""
        return self._codes_lock

    def kept_codes(self, n: int):
        """For a caller's own launch of `kernels.latent.assign_code_rows` over n codes, under `codes_lock`:
        room for n new rows (the table grown here) -> (the occupancy branch's arrays, the kept codes' hash
        keys, their rows, the fill counts, the table, the row limit to pass); None where the kept codes and
        n new ones could pass the limit (`code_rows` then starts the table afresh)."""
        limit = min(self.CODE_CACHE, len(self._hash[3][0]) // 2)
        keys, key_rows, filled, (_, filled_host) = self._hash
        if int(filled_host[0]) + n > limit:
            return None
        self._reserve(int(filled_host[0]) + n)
        filled_host[1] = 0
        return self._model_arrays(), keys, key_rows, filled, self._table, limit

    @property
    def _filled(self) -> int:
        """Rows of `code_table` in use (the kernel's count)."""
        return int(self._hash[3][1][0])

    def _rows_launch(self, n: int):
        """`code_rows_kernel`'s recorded launch with staging for at least n codes -> (launch, host views of
        the codes, the counts and the rows)."""
        if self._rows_staging is None or n > self._rows_staging[1].shape[0]:
            from ..device import RecordedLaunch, init_warp
            from ..kernels import latent

            wp = init_warp()
            capacity = max(n, 2048, 2 * (self._rows_staging[1].shape[0] if self._rows_staging else 0))
            codes_in = wp.zeros(capacity, dtype=wp.uint64, device="cpu")
            count = wp.zeros(2, dtype=wp.int32, device="cpu")
            rows = wp.zeros(capacity, dtype=wp.int32, device="cpu")
            keys, key_rows, filled, _ = self._hash
            launch = RecordedLaunch(wp.launch(latent.code_rows_kernel, dim=1,
                                              inputs=[*self._model_arrays(), codes_in, count, keys, key_rows, filled,
                                                      self._table],
                                              outputs=[rows], device="cpu", record_cmd=True))
            self._rows_staging = (launch, codes_in.numpy(), count.numpy(), rows.numpy(), (codes_in, count, rows))
        return self._rows_staging[:4]

    def code_part(self, codes) -> np.ndarray:
        """(N,) uint64 codes -> (N, units): the first layer's occupancy part (kept as `code_rows` keeps it)."""
        with self._codes_lock:  # (re-entrant: the rows stay valid until it is released)
            rows, _ = self.code_rows(codes)
            return self._table_host[rows, :self.units].copy()

    @property
    def code_table(self):
        """The kept occupancy parts: a wp.array (rows, units padded to 8) on the CPU; `code_rows` index
        it. It is replaced when it grows: read it after `code_rows`, under the caller's own lock."""
        return self._table

    def _reserve(self, rows: int) -> None:
        """A code table of at least `rows` rows (doubled, the filled rows copied)."""
        if rows > self._table.shape[0]:
            from ..device import init_warp

            grown = init_warp().zeros((max(2 * self._table.shape[0], rows), self._table.shape[1]), dtype=float,
                                      device="cpu")
            host = grown.numpy()
            host[:self._filled] = self._table_host[:self._filled]
            self._table, self._table_host = grown, host

    def _reset(self, capacity: int = 1024) -> None:
        """An empty table (a new generation: rows handed out before no longer hold); the hash table of
        its codes, 2 x CODE_CACHE slots (at most half full), emptied."""
        from ..device import init_warp

        wp = init_warp()
        self._table = wp.zeros((capacity, -(-self.units // 8) * 8), dtype=float, device="cpu")
        self._table_host = self._table.numpy()
        if getattr(self, "_hash", None) is None:
            keys = wp.zeros(2 * self.CODE_CACHE, dtype=wp.uint64, device="cpu")
            filled = wp.zeros(2, dtype=wp.int32, device="cpu")
            self._hash = (keys, wp.zeros(2 * self.CODE_CACHE, dtype=wp.int32, device="cpu"), filled,
                          (keys.numpy(), filled.numpy()))
        keys_host, filled_host = self._hash[3]
        keys_host[:] = 0
        filled_host[:] = 0
        self.generation = getattr(self, "generation", -1) + 1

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

