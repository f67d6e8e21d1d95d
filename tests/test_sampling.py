"""The samplers against numpy: the GMM mixed with uniform (its distribution, statistically), the
mixture-centre choice of BiEST's local sampling and Experience.CONNECT's nearest components (Warp scalar
and CPU SIMD)."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from firewarp.kernels import sampling, types
from firewarp.planning.samplers import Sampler
from firewarp.upload import put_samplers


@wp.kernel
def _near_center_kernel(sampler: types.SamplerArrays, k0: int, k1: int, work: wp.array2d(dtype=float),
                        r2: float, u_in: wp.array(dtype=float), out: wp.array(dtype=wp.int32)):
    i = wp.tid()
    out[i] = sampling.near_center(sampler, k0, k1, work, i, r2, u_in[i], work.shape[1])


def _reference(centers, queries, r2, u, k0, k1):
    d2 = ((queries[:, None, :] - centers[None, k0:k1]) ** 2).sum(-1)
    out = []
    for row, ui in zip(d2, u):
        hits = np.flatnonzero(row <= r2) + k0
        out.append(-1 if len(hits) == 0 else hits[min(int(ui * len(hits)), len(hits) - 1)])
    return np.array(out)


@pytest.mark.parametrize("simd", [False, True])
def test_near_center_matches_numpy(simd):
    rng = np.random.default_rng(4)
    dof, n_centers, n_queries = 8, 203, 300  # 203: not a multiple of 8
    centers = rng.uniform(-1, 1, (n_centers, dof)).astype(np.float32)
    queries = rng.uniform(-1, 1, (n_queries, dof)).astype(np.float32)
    u = rng.uniform(0, 1, n_queries).astype(np.float32)
    u[:3] = [0.0, 0.999999, 0.5]
    arrays = put_samplers([Sampler.gmm(centers, sigma2=0.2, mix=0.5)], dof, "cpu", simd=simd)
    assert arrays.simd == int(simd)
    r2 = 1.6
    for k0, k1 in ((0, n_centers), (5, 77), (9, 10), (30, 30)):
        out = wp.zeros(n_queries, dtype=wp.int32, device="cpu")
        wp.launch(_near_center_kernel, dim=n_queries,
                  inputs=[arrays, k0, k1, wp.array(queries, dtype=float, device="cpu"), r2,
                          wp.array(u, dtype=float, device="cpu")], outputs=[out], device="cpu")
        expected = _reference(centers, queries, r2, u, k0, k1)
        if k1 - k0 > 50:
            assert 0 < (expected >= 0).mean() < 1  # some queries near centres, some not
        np.testing.assert_array_equal(out.numpy(), expected)


@wp.kernel
def _sample_kernel(sampler: types.SamplerArrays, robot: types.RobotArrays, mix: float, per: int,
                   rng: wp.array(dtype=wp.uint32), out: wp.array2d(dtype=float), from_mix: wp.array(dtype=wp.int32)):
    i = wp.tid()
    rng[i] = wp.rand_init(12345, i)
    for k in range(per):  # consecutive draws of one stream
        row = i * per + k
        from_mix[row] = wp.where(sampling.sample_state(sampler, robot, 0, mix, rng, i, out, row), 1, 0)


def _draw(centers, sigma2, mix, lower, upper, n=40_000, per=4, wide=0.0):
    dof = len(lower)
    robot = types.RobotArrays()
    robot.lower = wp.array(np.asarray(lower, np.float32), dtype=float, device="cpu")
    robot.upper = wp.array(np.asarray(upper, np.float32), dtype=float, device="cpu")
    robot.dof = dof
    arrays = put_samplers([Sampler.gmm(centers, sigma2=sigma2, mix=max(mix, 1e-6), wide=wide)], dof, "cpu")
    out = wp.zeros((n, dof), dtype=float, device="cpu")
    flags = wp.zeros(n, dtype=wp.int32, device="cpu")
    wp.launch(_sample_kernel, dim=n // per, inputs=[arrays, robot, mix, per, wp.zeros(n // per, dtype=wp.uint32),
                                                    out, flags], device="cpu")
    return out.numpy().astype(np.float64), flags.numpy().astype(bool)


@pytest.mark.parametrize("dof", [8, 7])  # 7: the last Gaussian pair is used by half
def test_gmm_sampler_has_the_mixture_distribution(dof):
    """lambda of the samples from the mixture, the components equally likely, N(centre, sigma^2 I)
    around them (normal, unit variance, uncorrelated coordinates), uniform otherwise."""
    from scipy import stats

    sigma2, mix = 0.2, 0.5
    lower, upper = np.full(dof, -20.0), np.full(dof, 20.0)  # far: no clamping
    centers = np.zeros((3, dof))
    centers[:, 0] = [-8.0, 0.0, 8.0]
    centers[:, 1] = [1.0, -2.0, 3.0]
    x, from_mix = _draw(centers, sigma2, mix, lower, upper)
    n = len(x)
    assert abs(from_mix.mean() - mix) < 5 * np.sqrt(mix * (1 - mix) / n)
    g = x[from_mix]
    component = np.argmin(np.abs(g[:, :1] - centers[:, 0]), axis=1)
    assert stats.chisquare(np.bincount(component, minlength=3)).pvalue > 1e-4
    z = (g - centers[component]) / np.sqrt(sigma2)
    for j in range(dof):
        assert stats.kstest(z[:, j], "norm").pvalue > 1e-4, j
    np.testing.assert_allclose(z.mean(0), 0, atol=5 / np.sqrt(len(z)))
    np.testing.assert_allclose(np.cov(z.T), np.eye(dof), atol=0.05)  # unit variance, no correlation
    u = x[~from_mix]
    for j in range(dof):
        assert stats.kstest(u[:, j], "uniform", args=(lower[j], upper[j] - lower[j])).pvalue > 1e-4, j


def test_wide_share_draws_that_share_at_twice_sigma():
    """`Sampler.wide` (firewarp's CONNECT): a sample's whole deviation is N(0, sigma^2 I) or, with probability
    `wide`, N(0, 4 sigma^2 I): its squared length over sigma^2 is chi^2(dof) mixed with 4 chi^2(dof), and its
    direction is isotropic either way; the mixture's share and the components' balance stay as they are."""
    from scipy import stats

    dof, sigma2, mix, wide = 8, 0.2, 0.6, 0.3
    lower, upper = np.full(dof, -40.0), np.full(dof, 40.0)  # far: no clamping
    centers = np.zeros((2, dof))
    centers[:, 0] = [-15.0, 15.0]
    x, from_mix = _draw(centers, sigma2, mix, lower, upper, wide=wide)
    assert abs(from_mix.mean() - mix) < 5 * np.sqrt(mix * (1 - mix) / len(x))
    g = x[from_mix]
    component = (g[:, 0] > 0).astype(int)
    assert stats.chisquare(np.bincount(component, minlength=2)).pvalue > 1e-4
    d = g - centers[component]
    r2 = (d ** 2).sum(1) / sigma2
    mixed = lambda t: (1 - wide) * stats.chi2.cdf(t, dof) + wide * stats.chi2.cdf(t / 4, dof)  # noqa: E731
    assert stats.kstest(r2, mixed).pvalue > 1e-4
    assert stats.kstest(r2, "chi2", args=(dof,)).pvalue < 1e-6  # (not one spread)
    np.testing.assert_allclose(np.cov(d.T) / sigma2, np.eye(dof) * (1 - wide + 4 * wide), atol=0.1)


def test_gmm_sampler_matches_numpy_with_clamping():
    """Tight limits, a centre on one: the kernel's samples and numpy's (same mixture, clamped) are
    alike coordinate by coordinate (two-sample KS, and the mass clamped onto the upper limit)."""
    from scipy import stats

    rng = np.random.default_rng(0)
    dof, sigma2, mix = 8, 0.2, 0.5
    lower, upper = np.full(dof, -0.5), np.full(dof, 0.5)
    lower[1], upper[1] = 0.0, 0.38  # Fetch's torso
    centers = rng.uniform(lower, upper, (40, dof))
    centers[0, 0] = upper[0]
    x, from_mix = _draw(centers, sigma2, mix, lower, upper)
    n = len(x)
    pick = rng.random(n) < mix
    k = rng.integers(0, len(centers), n)
    ref = np.where(pick[:, None], np.clip(centers[k] + rng.normal(0, np.sqrt(sigma2), (n, dof)), lower, upper),
                   rng.uniform(lower, upper, (n, dof))).astype(np.float32).astype(np.float64)  # as the kernel's
    top = upper.astype(np.float32).astype(np.float64)
    for j in range(dof):
        assert stats.ks_2samp(x[:, j], ref[:, j]).pvalue > 1e-4, j
        assert abs(np.mean(x[:, j] == top[j]) - np.mean(ref[:, j] == top[j])) < 0.01, j
    assert abs(from_mix.mean() - mix) < 5 * np.sqrt(mix * (1 - mix) / n)
    assert np.all((x >= lower.astype(np.float32)) & (x <= top))


@wp.kernel
def _select_kernel(sampler: types.SamplerArrays, k0: int, n: int, target: wp.array2d(dtype=float), count: int,
                   order: wp.array2d(dtype=wp.int32), keys: wp.array2d(dtype=float),
                   selected: wp.array(dtype=wp.int32)):
    b = wp.tid()
    selected[b] = sampling.select_nearest_center(sampler, k0, n, target, b, count, order, keys, b)


@pytest.mark.parametrize("simd", [False, True])
@pytest.mark.parametrize("n,count", [(203, 40), (203, 1), (203, 203), (17, 40), (0, 5), (64, 63), (2000, 100)])
def test_select_nearest_matches_numpy(n, count, simd):
    """The selection's first entries are the centres nearest each target (ties: any of them), by rows and
    by the SIMD column scan; the environment's centres start at an offset k0 that is not a multiple of 8."""
    rng = np.random.default_rng(n + count)
    k0, dof, targets = 3, 8, 12
    centers = rng.uniform(-1, 1, (k0 + n + 2, dof)).astype(np.float32)
    if n:
        centers[k0 + n // 2] = centers[k0]  # a duplicate: equal distances
    # The environment's centres are rows k0 .. k0 + n; the 2 past them (the third environment's) are never chosen.
    parts = [centers[:k0], centers[k0:k0 + n], centers[k0 + n:]]
    arrays = put_samplers([Sampler.gmm(c) if len(c) else Sampler.uniform(dof) for c in parts], dof, "cpu", simd=simd)
    assert arrays.simd == int(simd)
    queries = rng.uniform(-1, 1, (targets, dof)).astype(np.float32)
    queries[0] = -2.0  # outside the box: the centres' order by distance differs from the others'
    order = wp.full((targets, max(n, 1)), -1, dtype=wp.int32)
    keys = wp.zeros((targets, max(count, 1)), dtype=float)
    selected = wp.zeros(targets, dtype=wp.int32)
    wp.launch(_select_kernel, dim=targets, inputs=[arrays, k0, n, wp.array(queries, dtype=float), count, order, keys,
                                                   selected])
    m = min(n, count)
    np.testing.assert_array_equal(selected.numpy(), m)
    for b in range(targets):
        row = order.numpy()[b, :m]
        assert len(set(row.tolist())) == m and row.min(initial=0) >= 0 and row.max(initial=0) < max(n, 1)
        if n == 0:
            continue
        d2 = ((centers[k0:k0 + n].astype(np.float64) - queries[b]) ** 2).sum(1)
        assert d2[row].max() <= np.sort(d2)[m - 1] + 1e-5  # the m chosen are the m nearest
