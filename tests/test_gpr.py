"""khalasi_gpr core: scikit-learn agreement, the sliding window, the prior, batching,
grid orientation and the local flow gradients.

scikit-learn is the reference.  ``GaussianProcessRegressor(C(s^2) * RBF(l),
alpha=n^2, optimizer=None)`` fitted on ``y - mean(y)`` (our constant prior mean)
is the same model as ours: the noise enters through ``alpha`` only in the
training covariance, so sklearn's ``return_std`` is the latent function's std,
exactly what the reconstructor returns (the test holds it to 1e-9).  Written
with a ``WhiteKernel(n^2)`` instead of ``alpha``, sklearn's std would include
the observation noise, ``std_sklearn^2 = std^2 + n^2``: that is the only
documented difference, and a test checks it too.
"""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as C

from khalasi_gpr import BatchedFlowReconstructor, FlowReconstructor, GPRConfig
from khalasi_policy.observation import grid_gradients


def field(x, y):
    """A smooth test current (m/s), a few length scales across."""
    return 0.1 * np.sin(x / 12.0) * np.cos(y / 15.0) + 0.05, 0.08 * np.cos(x / 9.0 + y / 20.0) - 0.02


def drifter_samples(n, seed=0, t0=0.0):
    """A wiggly track, 0.5 s apart, with the test field's values on it."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    x = -10.0 + 0.45 * k + rng.normal(0, 0.2, n)
    y = 3.0 * np.sin(k / 9.0) + 0.3 * k * rng.uniform(-1, 1) + rng.normal(0, 0.2, n)
    u, v = field(x, y)
    return x, y, t0 + 0.5 * k, u, v


def fill(rec, samples):
    for x, y, t, u, v in zip(*samples):
        rec.add(x, y, t, u, v)
    return rec


def sklearn_grid(rec: FlowReconstructor, cx, cy, white=False):
    """sklearn's mean and std (2, N, N) on the reconstructor's grid, one GP per component."""
    pos, val, _ = rec.window()
    xs, ys = rec.grid_coordinates(cx, cy)
    gx, gy = np.meshgrid(xs, ys)                       # gx[j, i] = xs[i]: rows y, columns x
    query = np.stack([gx.ravel(), gy.ravel()], -1)
    mean, std = [], []
    for c in range(2):
        s2, l, n2 = rec.signal_std[c] ** 2, rec.length_scale[c], rec.noise_std[c] ** 2
        prior = val[:, c].mean()
        if white:
            gp = GaussianProcessRegressor(C(s2) * RBF(l) + WhiteKernel(n2), alpha=0.0, optimizer=None)
        else:
            gp = GaussianProcessRegressor(C(s2) * RBF(l), alpha=n2, optimizer=None)
        gp.fit(pos, val[:, c] - prior)
        m, s = gp.predict(query, return_std=True)
        mean.append((m + prior).reshape(gx.shape))
        std.append(s.reshape(gx.shape))
    return np.array(mean), np.array(std)


def direct_reference(rec: FlowReconstructor, cx, cy):
    """The textbook formulas with explicit (N^2, n) cross-covariances (no separability)."""
    pos, val, _ = rec.window()
    xs, ys = rec.grid_coordinates(cx, cy)
    gx, gy = np.meshgrid(xs, ys)
    q = np.stack([gx.ravel(), gy.ravel()], -1)
    mean, std = [], []
    for c in range(2):
        s2, l2, n2 = rec.signal_std[c] ** 2, rec.length_scale[c] ** 2, rec.noise_std[c] ** 2
        K = s2 * np.exp(-0.5 * ((pos[:, None] - pos[None]) ** 2).sum(-1) / l2) + n2 * np.eye(len(pos))
        Ks = s2 * np.exp(-0.5 * ((q[:, None] - pos[None]) ** 2).sum(-1) / l2)
        prior = val[:, c].mean()
        mean.append((prior + Ks @ np.linalg.solve(K, val[:, c] - prior)).reshape(gx.shape))
        var = s2 - np.einsum("gs,gs->g", Ks @ np.linalg.inv(K), Ks)
        std.append(np.sqrt(np.maximum(var, 0)).reshape(gx.shape))
    return np.array(mean), np.array(std)


# --------------------------------------------------------------------------- scikit-learn

@pytest.mark.parametrize("n_samples", [1, 7, 55, 80])
def test_mean_and_std_match_sklearn(n_samples):
    rec = fill(FlowReconstructor(GPRConfig(grid_size=24, extent=48.0)), drifter_samples(n_samples, seed=n_samples))
    cx, cy = 2.3, -1.7
    mean, std = rec.predict(cx, cy)
    ref_mean, ref_std = sklearn_grid(rec, cx, cy)
    assert mean.shape == std.shape == (2, 24, 24)
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-6)
    np.testing.assert_allclose(std, ref_std, rtol=0, atol=1e-9)
    # and the comparison is not vacuous: the map does vary over the grid (with one
    # sample the residual is zero, so the mean is that sample everywhere)
    assert np.ptp(std[0]) > 0.02
    assert np.ptp(mean[0]) > 0.02 if n_samples > 1 else np.all(np.ptp(mean, axis=(1, 2)) == 0.0)


def test_sklearn_whitekernel_std_differs_only_by_the_noise_term():
    rec = fill(FlowReconstructor(GPRConfig(grid_size=16, extent=40.0)), drifter_samples(55, seed=3))
    mean, std = rec.predict(0.0, 0.0)
    w_mean, w_std = sklearn_grid(rec, 0.0, 0.0, white=True)
    np.testing.assert_allclose(mean, w_mean, rtol=0, atol=1e-6)
    noise2 = rec.noise_std[:, None, None] ** 2
    np.testing.assert_allclose(w_std ** 2, std ** 2 + noise2, rtol=0, atol=1e-9)


def test_per_component_hyperparameters_match_sklearn():
    cfg = GPRConfig(grid_size=12, extent=30.0, length_scale=(6.0, 14.0), signal_std=(0.2, 0.05),
                    noise_std=(0.02, 0.005))
    rec = fill(FlowReconstructor(cfg), drifter_samples(40, seed=5))
    mean, std = rec.predict(-3.0, 1.0)
    ref_mean, ref_std = sklearn_grid(rec, -3.0, 1.0)
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-6)
    np.testing.assert_allclose(std, ref_std, rtol=0, atol=1e-9)


@pytest.mark.parametrize("grid_size, n_samples", [(64, 55), (16, 55), (9, 20)])
def test_fast_variance_equals_the_direct_formula(grid_size, n_samples):
    """The pair-product variance gives the textbook numbers (the env trains on them)."""
    rec = fill(FlowReconstructor(GPRConfig(grid_size=grid_size)), drifter_samples(n_samples + 9, seed=11))
    mean, std = rec.predict(1.0, 2.0)
    ref_mean, ref_std = direct_reference(rec, 1.0, 2.0)
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(std, ref_std, rtol=0, atol=1e-9)


def test_hyperparameters_are_exposed_from_the_config():
    cfg = GPRConfig(length_scale=(5.0, 6.0), signal_std=0.1, noise_std=(0.01, 0.02))
    rec = FlowReconstructor(cfg)
    np.testing.assert_array_equal(rec.length_scale, [5.0, 6.0])
    np.testing.assert_array_equal(rec.signal_std, [0.1, 0.1])
    np.testing.assert_array_equal(rec.noise_std, [0.01, 0.02])
    assert FlowReconstructor(t_limit=10).t_limit == 10


@pytest.mark.parametrize("bad", [dict(t_limit=0), dict(grid_size=1), dict(extent=0.0), dict(extent=float("nan")),
                                 dict(length_scale=-1.0), dict(signal_std=(0.1, 0.0)),
                                 dict(noise_std=float("inf"))])
def test_config_rejects_invalid_values(bad):
    with pytest.raises(ValueError):
        GPRConfig(**bad)


# --------------------------------------------------------------------------- window

def test_window_slides_and_drops_the_oldest_at_t_limit():
    cfg = GPRConfig(t_limit=10, grid_size=8, extent=40.0)
    samples = drifter_samples(23, seed=2)
    rec = FlowReconstructor(cfg)
    for k, s in enumerate(zip(*samples)):
        rec.add(*s)
        assert len(rec) == min(k + 1, 10)
    pos, val, t = rec.window()
    np.testing.assert_array_equal(t, samples[2][-10:])            # the last ten, oldest first
    np.testing.assert_array_equal(pos[:, 0], samples[0][-10:])
    np.testing.assert_array_equal(val[:, 1], samples[4][-10:])
    # the map is that of a window holding only those ten samples
    fresh = fill(FlowReconstructor(cfg), tuple(a[-10:] for a in samples))
    for a, b in zip(rec.predict(0.5, 0.5), fresh.predict(0.5, 0.5)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    # ... and differs from one that still held the dropped sample
    longer = fill(FlowReconstructor(GPRConfig(t_limit=11, grid_size=8, extent=40.0)), tuple(a[-11:] for a in samples))
    assert np.abs(longer.predict(0.5, 0.5)[0] - rec.predict(0.5, 0.5)[0]).max() > 1e-6


def test_reset_empties_the_window_to_the_prior():
    rec = fill(FlowReconstructor(GPRConfig(grid_size=8)), drifter_samples(30))
    rec.reset()
    assert len(rec) == 0 and rec.window()[0].shape == (0, 2)
    mean, std = rec.predict(0.0, 0.0)
    assert np.all(mean == 0.0)
    np.testing.assert_array_equal(std, np.broadcast_to(rec.signal_std[:, None, None], std.shape))
    # refilling after a reset gives the same map as a new reconstructor
    samples = drifter_samples(12, seed=4)
    fill(rec, samples)
    for a, b in zip(rec.predict(1.0, 1.0), fill(FlowReconstructor(GPRConfig(grid_size=8)), samples).predict(1.0, 1.0)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


def test_empty_window_gives_the_prior_only_grid():
    rec = FlowReconstructor(GPRConfig(grid_size=6, signal_std=(0.07, 0.03)))
    mean, std = rec.predict(123.0, -45.0)
    assert mean.shape == std.shape == (2, 6, 6)
    assert np.all(mean == 0.0)
    assert np.all(std[0] == 0.07) and np.all(std[1] == 0.03)
    np.testing.assert_array_equal(rec.local_gradients(123.0, -45.0), np.zeros((2, 2)))


def test_far_from_the_samples_the_map_reverts_to_the_window_mean_and_prior_std():
    samples = drifter_samples(55, seed=6)
    rec = fill(FlowReconstructor(GPRConfig(grid_size=8)), samples)
    mean, std = rec.predict(2000.0, -3000.0)
    np.testing.assert_allclose(mean[0], samples[3].mean(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(mean[1], samples[4].mean(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(std, np.broadcast_to(rec.signal_std[:, None, None], std.shape), rtol=0, atol=1e-15)
    # near the samples, the std is far below the prior
    near = rec.predict(samples[0][-1], samples[1][-1])[1]
    assert near.min() < 0.2 * rec.signal_std.min()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("which", range(5))
def test_add_rejects_non_finite_samples(bad, which):
    rec = fill(FlowReconstructor(GPRConfig(grid_size=4)), drifter_samples(3))
    before = [a.copy() for a in rec.window()]
    args = [1.0, 2.0, 10.0, 0.1, -0.1]
    args[which] = bad
    with pytest.raises(ValueError):
        rec.add(*args)
    assert len(rec) == 3
    for a, b in zip(before, rec.window()):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------- batching

def test_batched_equals_single_windows():
    cfg = GPRConfig(t_limit=20, grid_size=12, extent=40.0)
    B = 4
    rng = np.random.default_rng(9)
    batch = BatchedFlowReconstructor(B, cfg)
    singles = [FlowReconstructor(cfg) for _ in range(B)]
    for k in range(45):
        x, y = rng.uniform(-15, 15, B), rng.uniform(-15, 15, B)
        u, v = field(x, y)
        mask = rng.random(B) < [1.0, 0.7, 0.3, 0.0]              # window 3 stays empty
        if k == 30:
            batch.reset([1])
            singles[1].reset()
        batch.add(x, y, 0.5 * k, u, v, mask=mask)
        for b in np.flatnonzero(mask):
            singles[b].add(x[b], y[b], 0.5 * k, u[b], v[b])
    cx, cy = rng.uniform(-5, 5, B), rng.uniform(-5, 5, B)
    mean, std = batch.predict(cx, cy)
    grads = batch.local_gradients(cx, cy)
    for b in range(B):
        m, s = singles[b].predict(cx[b], cy[b])
        np.testing.assert_allclose(mean[b], m, rtol=0, atol=1e-12)
        np.testing.assert_allclose(std[b], s, rtol=0, atol=1e-12)
        np.testing.assert_allclose(grads[b], singles[b].local_gradients(cx[b], cy[b]), rtol=0, atol=1e-12)
        assert batch.count[b] == len(singles[b])
    assert batch.count[3] == 0 and np.all(mean[3] == 0)


@pytest.mark.parametrize("grid_size", [64, 16])
def test_pair_and_direct_variance_paths_agree(monkeypatch, grid_size):
    """Large grids use the pair products, small ones the direct cross-covariance: same numbers."""
    rec = fill(FlowReconstructor(GPRConfig(grid_size=grid_size)), drifter_samples(60, seed=12))
    default = rec.predict(0.5, -0.5)
    uses_pairs = BatchedFlowReconstructor._use_pairs(grid_size, 55)
    assert uses_pairs == (grid_size == 64)
    monkeypatch.setattr(BatchedFlowReconstructor, "_use_pairs", staticmethod(lambda N, L: not uses_pairs))
    other = rec.predict(0.5, -0.5)
    np.testing.assert_array_equal(default[0], other[0])
    np.testing.assert_allclose(default[1], other[1], rtol=0, atol=1e-10)


def test_batched_variance_blocks_do_not_change_results(monkeypatch):
    """Windows are processed in cache-sized blocks; any block size gives the same numbers."""
    cfg = GPRConfig(grid_size=24)                 # 3 N >= t_limit: the pair path
    assert BatchedFlowReconstructor._use_pairs(cfg.grid_size, cfg.t_limit)
    rng = np.random.default_rng(1)
    batch = BatchedFlowReconstructor(5, cfg)
    for k in range(60):
        x, y = rng.uniform(-20, 20, 5), rng.uniform(-20, 20, 5)
        batch.add(x, y, 0.5 * k, *field(x, y))
    ref = batch.predict(np.zeros(5), np.ones(5))[1]
    monkeypatch.setattr(BatchedFlowReconstructor, "_BLOCK_BYTES", 1)
    np.testing.assert_array_equal(batch.predict(np.zeros(5), np.ones(5))[1], ref)


# --------------------------------------------------------------------------- geometry

def test_grid_coordinates_are_agent_centred_cell_centres():
    rec = FlowReconstructor(GPRConfig(grid_size=4, extent=8.0))
    xs, ys = rec.grid_coordinates(10.0, -2.0)
    np.testing.assert_array_equal(xs, [7.0, 9.0, 11.0, 13.0])
    np.testing.assert_array_equal(ys, [-5.0, -3.0, -1.0, 1.0])


def test_rows_are_y_and_columns_are_x():
    """A flow that varies only in x shows up along columns; one varying in y along rows."""
    cfg = GPRConfig(grid_size=16, extent=32.0)
    rec = FlowReconstructor(cfg)
    rng = np.random.default_rng(0)
    gx, gy = rng.uniform(-16, 16, 55), rng.uniform(-16, 16, 55)
    for k in range(55):
        rec.add(gx[k], gy[k], 0.5 * k, 0.01 * gx[k], -0.01 * gy[k])     # vx = 0.01 x, vy = -0.01 y
    mean, _ = rec.predict(0.0, 0.0)
    xs, ys = rec.grid_coordinates(0.0, 0.0)
    inner = slice(4, 12)
    vx, vy = mean[0][inner, inner], mean[1][inner, inner]
    # vx rises along a row (with column index = x) and hardly changes down a column
    # (a GP with an RBF prior only approximates a linear field; swapped axes would be off by up to 0.14)
    np.testing.assert_allclose(vx, 0.01 * xs[None, inner].repeat(8, 0), rtol=0, atol=1e-2)
    np.testing.assert_allclose(vy, -0.01 * ys[inner, None].repeat(8, 1), rtol=0, atol=1e-2)
    assert np.ptp(vx, axis=1).min() > 0.05 and np.ptp(vx, axis=0).max() < 0.01


# --------------------------------------------------------------------------- gradients

def mean_at(rec: FlowReconstructor, x, y):
    """The posterior mean at one point: cell (0, 0) of a 2 x 2 grid centred half a cell up-right."""
    h = rec.config.resolution
    return rec.predict(x + 0.5 * h, y + 0.5 * h, return_std=False)[0][:, 0, 0]


def test_local_gradients_match_finite_differences_of_the_mean():
    samples = drifter_samples(55, seed=8)
    rec = fill(FlowReconstructor(GPRConfig(grid_size=2, extent=1.0)), samples)
    x, y = samples[0][-1] + 1.3, samples[1][-1] - 0.7
    # (test_point_mean_helper_evaluates_the_requested_point checks mean_at itself)
    e = 1e-4
    fd = np.stack([(mean_at(rec, x + e, y) - mean_at(rec, x - e, y)) / (2 * e),
                   (mean_at(rec, x, y + e) - mean_at(rec, x, y - e)) / (2 * e)], axis=-1)
    g = rec.local_gradients(x, y)
    assert g.shape == (2, 2)
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-8)
    assert np.abs(g).max() > 1e-3                       # a real gradient, not zeros


def test_point_mean_helper_evaluates_the_requested_point():
    samples = drifter_samples(30, seed=8)
    rec = fill(FlowReconstructor(GPRConfig(grid_size=2, extent=1.0)), samples)
    pos, val, _ = rec.window()
    x, y = 0.37, -1.21
    for c in range(2):
        s2, l2, n2 = rec.signal_std[c] ** 2, rec.length_scale[c] ** 2, rec.noise_std[c] ** 2
        K = s2 * np.exp(-0.5 * ((pos[:, None] - pos[None]) ** 2).sum(-1) / l2) + n2 * np.eye(len(pos))
        k = s2 * np.exp(-0.5 * ((np.array([x, y]) - pos) ** 2).sum(-1) / l2)
        prior = val[:, c].mean()
        assert abs(mean_at(rec, x, y)[c] - (prior + k @ np.linalg.solve(K, val[:, c] - prior))) < 1e-12


@pytest.mark.parametrize("grid_size, tol", [(64, 0.01), (16, 0.1)])
def test_env_grid_gradients_roughly_agree_with_local_gradients(grid_size, tol):
    """The policy's central differences of the 2 x 2 centre cells approximate the analytic gradient
    (measured: 0.2-0.3 % of the gradient at 1 m cells, 3-4 % at the policy's 4 m cells)."""
    samples = drifter_samples(55, seed=8)
    rec = fill(FlowReconstructor(GPRConfig(grid_size=grid_size, extent=64.0)), samples)
    errs, scales = [], []
    for x, y in [(samples[0][-1], samples[1][-1]), (0.0, 0.0), (5.0, 3.0)]:
        mean, _ = rec.predict(x, y)
        approx = grid_gradients(mean[None], rec.config.resolution)[0]
        exact = rec.local_gradients(x, y)
        errs.append(np.abs(approx - exact).max())
        scales.append(np.abs(exact).max())
    assert max(errs) < tol * max(scales), (errs, scales)


def test_optional_refit_every_k_updates_fits_the_window_by_marginal_likelihood():
    """refit_every=K re-fits (l, s, n) on the full window; 0 keeps the shipped values."""
    from khalasi_gpr import FlowReconstructor, GPRConfig

    rng = np.random.default_rng(3)
    fixed = FlowReconstructor(GPRConfig(t_limit=40))
    refit = FlowReconstructor(GPRConfig(t_limit=40), refit_every=20)
    # a field with a 25 m length scale and 0.3 m/s amplitude: far from the shipped prior
    for k in range(60):
        x, y = rng.uniform(0, 80, 2)
        vx, vy = 0.3 * np.sin(x / 25.0), 0.3 * np.cos(y / 25.0)
        fixed.add(x, y, 0.5 * k, vx, vy)
        refit.add(x, y, 0.5 * k, vx, vy)
    np.testing.assert_array_equal(fixed.length_scale, GPRConfig().length_scale)
    assert np.all(refit.length_scale > 1.5 * np.asarray(GPRConfig().length_scale))
    assert np.all(refit.signal_std > 1.5 * np.asarray(GPRConfig().signal_std))
    m, s = refit.predict(40.0, 40.0)
    assert np.all(np.isfinite(m)) and np.all(s >= 0)
