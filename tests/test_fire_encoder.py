"""FIRE's Siamese encoder and its training: size, loss, determinism, resuming."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from firewarp.fire.database import FireDatabase
from firewarp.fire.encoder import (EncoderConfig, FireEncoder, InferenceEncoder, ModelFormatError, contrastive_loss,
                                   load_model)
from firewarp.fire.primitives import NUM_BITS, bits_code
from firewarp.fire.train import TrainConfig, TrainingError, train


def test_parameter_count_is_about_3500():
    model = FireEncoder()
    n = model.num_parameters()
    print(f"FIRE encoder parameters: {n}")
    assert 3000 <= n <= 4500
    z = model(torch.rand(7, EncoderConfig().num_inputs))
    assert z.shape == (7, 8)


@pytest.mark.parametrize("config", [EncoderConfig(), EncoderConfig(hidden=(), output_relu=True),
                                    EncoderConfig(hidden=(12,), conv_channels=4, output_relu=True),
                                    EncoderConfig(conv_channels=16)])
def test_inference_encoder_matches_the_trained_network(config):
    torch.manual_seed(0)
    model = FireEncoder(config)
    rng = np.random.default_rng(1)
    n = 300
    bits = rng.random((n, NUM_BITS)) < rng.uniform(0.05, 0.6, (n, 1))
    bits[n // 2:] = bits[:n - n // 2]  # grids that share a code, as a workspace's do
    aux = rng.normal(0.5, 0.4, (n, config.aux_inputs))
    features = np.concatenate([bits, aux], axis=1).astype(np.float32)
    model.set_normalization(features)
    fast = InferenceEncoder(model)
    expected = model.embed(features)
    np.testing.assert_allclose(fast.embed(features), expected, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(fast.embed_codes(bits_code(bits), aux), expected, rtol=1e-4, atol=1e-5)
    assert fast.embed(features[:0]).shape == (0, config.latent)
    # The code cache across calls: growing past its first table, and starting afresh when full.
    small = InferenceEncoder(model)
    small.CODE_CACHE = 100  # (the features hold 150 distinct codes)
    small._reset(capacity=16)  # (a first table of 16 rows)
    codes = bits_code(bits)
    direct = fast._code_part(codes)  # per code, no table
    generations, filled = [], []
    for part in (slice(0, 40), slice(0, 90), slice(60, 110), slice(100, 150), slice(100, 150)):
        np.testing.assert_allclose(small.code_part(codes[part]), direct[part], rtol=1e-6, atol=1e-7)
        rows, generation = small.code_rows(codes[part])
        np.testing.assert_array_equal(small.code_table.numpy()[rows, :small.units], direct[part])
        generations.append(generation)
        filled.append(small._filled)
    assert small.code_table.shape[0] >= 90 > 16  # grown
    # 40 | + 50 new | + 20 new > 100: afresh with those 50 | + 40 new | repeated: nothing new
    assert generations == [generations[0] + k for k in (0, 0, 1, 1, 1)] and filled == [40, 90, 50, 90, 90]
    with pytest.raises(ValueError, match="more than 100 distinct occupancy codes"):
        small.code_rows(codes)  # (150 distinct)


def test_code_rows_through_a_small_hash_table(monkeypatch):
    """The kept codes' hash table probes past occupied slots: at 4 codes in 8 slots most code sets
    collide, and every code still gets its own row, its part, and the same row when asked again."""
    torch.manual_seed(0)
    model = FireEncoder(EncoderConfig())
    rng = np.random.default_rng(5)
    monkeypatch.setattr(InferenceEncoder, "CODE_CACHE", 4)  # (the hash table: 2 x 4 slots)
    small, direct = InferenceEncoder(model), InferenceEncoder(model)
    assert small._hash[0].shape[0] == 8
    for trial in range(12):
        codes = rng.integers(1, 2**63, 4, dtype=np.uint64)
        rows, _ = small.code_rows(np.r_[codes, codes[::-1]])
        assert len(set(rows[:4].tolist())) == 4 and (rows[4:] == rows[:4][::-1]).all()
        np.testing.assert_array_equal(small.code_table.numpy()[rows[:4], :small.units], direct._code_part(codes))
        small.code_rows(codes[:1] + np.uint64(1))  # a fifth code: the table starts afresh


def test_contrastive_loss_matches_its_definition():
    zi, zj = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]), torch.tensor([[0.3, 0.4], [0.3, 0.4], [1.0, 0.0]])
    similar = torch.tensor([True, False, False])
    # d^2 = 0.25, 0.25, 1.0 -> 0.25, max(0, 0.5 - 0.25), max(0, 0.5 - 1)
    assert float(contrastive_loss(zi, zj, similar, 0.5)) == pytest.approx((0.25 + 0.25 + 0.0) / 3)


def toy_db(n=300, seed=0) -> FireDatabase:
    """Entries in twins (near-identical primitives = similar); dissimilar pairs are random."""
    rng = np.random.default_rng(seed)
    db = FireDatabase(dof=8, num_projections=10, side=0.08)
    base = {"key": rng.integers(-5, 5, (n, 3)), "code": rng.integers(1, 2**63, n).astype(np.uint64),
            "proj": rng.integers(0, 10, n), "x_proj": rng.uniform(0, 1.5, (n, 10))}
    twin = {k: v.copy() for k, v in base.items()}
    twin["x_proj"] = twin["x_proj"] + rng.normal(0, 0.01, (n, 10))
    entries = {k: np.concatenate([base[k], twin[k]]) for k in base}
    entries.update(sample=np.zeros(2 * n, int), prev=np.zeros(2 * n, int), next=np.zeros(2 * n, int))
    db.add_problem(1, "toy", rng.uniform(-1, 1, 8), True, np.zeros((1, 8)), entries)
    db.similar = np.stack([np.arange(n), np.arange(n) + n], 1)
    d = rng.integers(0, 2 * n, (n, 2))
    db.dissimilar = d[d[:, 0] % n != d[:, 1] % n]
    db.pair_problems = np.array([0])
    return db


def test_loss_decreases_on_a_toy_set(tmp_path):
    db = toy_db(120)
    cfg = TrainConfig(epochs=30, batch_size=32, seed=0)
    metrics = train(db, tmp_path / "m.pt", cfg, progress=False, log=lambda m: None)
    _, payload = load_model(tmp_path / "m.pt")
    history = payload["history"]
    assert len(history) == 30
    assert history[-1]["train_loss"] < 0.5 * history[0]["train_loss"]
    assert metrics["val_similar_within_R"] > 0.8
    assert metrics["val_dissimilar_beyond_R"] > 0.8


def test_training_is_deterministic_and_resumable(tmp_path):
    db = toy_db(40, seed=1)
    cfg = TrainConfig(epochs=4, batch_size=32, seed=3)
    train(db, tmp_path / "a.pt", cfg, progress=False, log=lambda m: None)
    train(db, tmp_path / "b.pt", TrainConfig(epochs=2, batch_size=32, seed=3), progress=False, log=lambda m: None)
    train(db, tmp_path / "b.pt", cfg, progress=False, log=lambda m: None)  # resumes at epoch 2
    a, pa = load_model(tmp_path / "a.pt")
    b, pb = load_model(tmp_path / "b.pt")
    assert pa["epoch"] == pb["epoch"] == 4
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items()):
        assert torch.equal(x, y), name
    with pytest.raises(TrainingError):  # other settings: refuses to resume
        train(db, tmp_path / "b.pt", TrainConfig(epochs=6, batch_size=16, seed=3), progress=False, log=lambda m: None)
    # A damaged checkpoint: a clear error, for loading and for resuming, and the file is left as it was.
    whole = (tmp_path / "b.pt").read_bytes()
    (tmp_path / "b.pt").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(ModelFormatError, match="not a readable FIRE model checkpoint"):
        load_model(tmp_path / "b.pt")
    with pytest.raises(TrainingError, match="cannot resume.*--overwrite"):
        train(db, tmp_path / "b.pt", TrainConfig(epochs=6, batch_size=32, seed=3), progress=False, log=lambda m: None)
    assert (tmp_path / "b.pt").read_bytes() == whole[: len(whole) // 2]
    torch.save({"format": "something-else"}, tmp_path / "c.pt")
    with pytest.raises(ModelFormatError, match="not a FIRE model checkpoint"):
        load_model(tmp_path / "c.pt")
    torch.save({**pa, "state_dict": {}}, tmp_path / "d.pt")
    with pytest.raises(ModelFormatError, match="damaged FIRE model checkpoint"):
        load_model(tmp_path / "d.pt")


def test_train_refuses_to_write_over_its_database(tmp_path):
    from click.testing import CliRunner

    from firewarp.cli.fire import train as train_command

    db_path = tmp_path / "db.npz"
    toy_db(40, seed=1).save(db_path)
    before = db_path.read_bytes()
    r = CliRunner().invoke(train_command, [str(db_path), "--out", str(db_path), "--overwrite", "--epochs", "1"])
    assert r.exit_code != 0 and "is the input database" in r.output
    assert db_path.read_bytes() == before
