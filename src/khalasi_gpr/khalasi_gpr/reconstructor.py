"""Sliding-window Gaussian-process reconstruction of the local flow (paper, Sec. IV-A).

One GP per velocity component with an RBF kernel over position,

    k(p, q) = s^2 exp(-|p - q|^2 / (2 l^2)),   observations y = f(p) + N(0, n^2),

and a constant prior mean equal to the window's mean, so far from the samples
the map reverts to the window's mean flow with the prior std ``s``.  The
returned std is the latent function's (it excludes the observation noise),
which is what scikit-learn's ``GaussianProcessRegressor(kernel=C(s^2) * RBF(l),
alpha=n^2, optimizer=None)`` returns for the same inputs.

Grid layout: an N x N grid of cell centres centred on the agent, ``extent``
metres on a side; ``mean[c, j, i]`` is component c (0 = vx east, 1 = vy north)
at ``x = xs[i]``, ``y = ys[j]``: rows go with y ascending (south to north),
columns with x ascending (west to east).  See :meth:`grid_coordinates`.

Speed: the RBF factorises over x and y on a regular grid, ``k(cell (j, i), s) =
ky[j, s] kx[i, s]`` with (N, n) factors, so the posterior mean is
``Ky diag(alpha) Kx^T``.  The variance reduction

    red[j, i] = sum_{s,t} K^-1[s, t] ky[j, s] ky[j, t] kx[i, s] kx[i, t]

is a single (N, P) x (P, N) product over the P = n (n + 1) / 2 sample pairs
s <= t (``Y[j, p] = c_p K^-1[s, t] ky[j, s] ky[j, t]``, ``X[i, p] = kx[i, s]
kx[i, t]``, c = 1 on the diagonal and 2 off it): N^2 n^2 / 2 multiply-adds
instead of the N^2 n^2 of forming the (N^2, n) cross-covariance and
multiplying it by K^-1, and no (N^2, n) array at all.  It builds 2 N P
factors, so for small grids (3 N < n, e.g. the policy's 16 x 16 at n = 55)
the direct (N^2, n) form is used instead.  The pair factors are
built one pair offset (t - s) at a time from contiguous slices, per block of
windows that fits in cache, into scratch buffers kept between calls.  The mean
is the direct formula's; the variance agrees with it to ~1e-15 (the std to
~1e-11 where it is near zero; tests/test_gpr.py).  ``benchmarks/gpr.py``
measures it against scikit-learn.  (A float32 variant is not offered: the
pair form cancels terms of size ~|K^-1| s^4 ~ 1 down to ~s^2 ~ 0.01, which
costs float32 ~4e-3 m/s in the std; a float32 Cholesky form keeps ~1e-6 but
needs the full n^2 N^2 product, so it is no faster.)
Count 0 (empty window): mean 0 and std = ``signal_std`` everywhere (the prior).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

# Length scale and signal std: medians of marginal-likelihood fits on 64 m
# windows around drifters in the single and double cylinder wakes
# (scripts/gpr_fit.py: vx l=9.62 s=0.094, vy l=9.13 s=0.088).  The fitted noise
# is ~1e-4 (the simulated sensor is exact); 0.01 m/s is a floor standing for a
# real sensor's accuracy that also keeps K well conditioned when consecutive
# samples lie 0.25 m apart.
DEFAULT_LENGTH_SCALE = (9.6, 9.1)
DEFAULT_SIGNAL_STD = (0.094, 0.088)
DEFAULT_NOISE_STD = (0.01, 0.01)


@dataclass(frozen=True)
class GPRConfig:
    """Everything that defines a reconstruction (SI)."""

    t_limit: int = 55                 # samples in the sliding window
    grid_size: int = 64               # N (cells per side)
    extent: float = 64.0              # m, side of the agent-centred grid
    length_scale: tuple = DEFAULT_LENGTH_SCALE   # m, (vx, vy)
    signal_std: tuple = DEFAULT_SIGNAL_STD       # m/s, (vx, vy)
    noise_std: tuple = DEFAULT_NOISE_STD         # m/s, (vx, vy)

    def __post_init__(self):
        if self.t_limit < 1 or self.grid_size < 2 or not self.extent > 0:
            raise ValueError(f"invalid GPRConfig: t_limit={self.t_limit}, grid_size={self.grid_size}, "
                             f"extent={self.extent}")
        for name in ("length_scale", "signal_std", "noise_std"):
            v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (2,))
            if not np.all(v > 0) or not np.all(np.isfinite(v)):
                raise ValueError(f"GPRConfig.{name} must be positive and finite, got {getattr(self, name)}")
            object.__setattr__(self, name, tuple(float(a) for a in v))

    @property
    def resolution(self) -> float:
        return self.extent / self.grid_size

    def offsets(self) -> np.ndarray:
        """Cell-centre offsets from the grid centre along one axis (N,)."""
        return (np.arange(self.grid_size) + 0.5) * self.resolution - 0.5 * self.extent

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


class BatchedFlowReconstructor:
    """B independent sliding windows reconstructed together (one per env).

    Windows are padded to ``t_limit``; padded slots get an identity kernel row
    and zero cross-covariance, which leaves the valid part's posterior exact.
    An instance keeps scratch buffers: use one per thread.
    """

    def __init__(self, n: int, config: GPRConfig = GPRConfig()):
        self.n = int(n)
        self.config = config
        L = config.t_limit
        self._pos = np.zeros((self.n, L, 2))
        self._val = np.zeros((self.n, L, 2))
        self._time = np.zeros((self.n, L))
        self.count = np.zeros(self.n, dtype=np.int64)   # samples held (<= t_limit)
        self._head = np.zeros(self.n, dtype=np.int64)   # next slot to overwrite
        self.length_scale = np.asarray(config.length_scale)
        self.signal_std = np.asarray(config.signal_std)
        self.noise_std = np.asarray(config.noise_std)
        self._offsets = config.offsets()

    # ---- window -----------------------------------------------------------------
    def reset(self, index=None) -> None:
        """Empty the windows at ``index`` (all when None)."""
        idx = slice(None) if index is None else index
        self.count[idx] = 0
        self._head[idx] = 0

    def add(self, x, y, t, vx, vy, mask=None) -> None:
        """Append one sample to every window (or to those where ``mask``)."""
        b = np.arange(self.n) if mask is None else np.flatnonzero(mask)
        if b.size == 0:
            return
        sel = lambda a: np.broadcast_to(np.asarray(a, dtype=np.float64), (self.n,))[b]
        x, y, t, vx, vy = sel(x), sel(y), sel(t), sel(vx), sel(vy)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(vx))
                and np.all(np.isfinite(vy)) and np.all(np.isfinite(t))):
            raise ValueError("GPR samples must be finite (drop NaN/inf before add)")
        h = self._head[b]
        self._pos[b, h, 0] = x
        self._pos[b, h, 1] = y
        self._val[b, h, 0] = vx
        self._val[b, h, 1] = vy
        self._time[b, h] = t
        self._head[b] = (h + 1) % self.config.t_limit
        self.count[b] = np.minimum(self.count[b] + 1, self.config.t_limit)

    def window(self, b: int):
        """The valid samples of window b, oldest first: (pos (n,2), val (n,2), time (n,))."""
        L = self.config.t_limit
        c = int(self.count[b])
        order = (np.arange(self._head[b] - c, self._head[b]) % L)
        return self._pos[b, order], self._val[b, order], self._time[b, order]

    # ---- posterior ----------------------------------------------------------------
    def _valid_mask(self) -> np.ndarray:
        L = self.config.t_limit
        # slots 0..count-1 are filled while the window grows; all once full
        return np.arange(L)[None, :] < self.count[:, None]

    def _solve(self):
        """Per component: prior mean (B,2), alpha (B,2,L), K^-1 (B,2,L,L), valid (B,L)."""
        L = self.config.t_limit
        full = bool(np.all(self.count == L))       # the usual case: skip the padding arithmetic
        vf = np.ones((self.n, L)) if full else self._valid_mask().astype(np.float64)
        px, py = self._pos[..., 0], self._pos[..., 1]
        dx = px[:, :, None] - px[:, None, :]
        dy = py[:, :, None] - py[:, None, :]
        d2 = dx * dx + dy * dy                                                       # (B,L,L)
        eye = np.eye(L)
        l2 = self.length_scale ** 2
        K = (self.signal_std[None, :, None, None] ** 2 * np.exp(-0.5 * d2[:, None] / l2[None, :, None, None]))
        noise = (self.noise_std[None, :, None, None] ** 2) * eye
        if full:
            prior = self._val.sum(axis=1) / L                                        # (B,2)
            K += noise
            resid = self._val - prior[:, None, :]                                     # (B,L,2)
        else:
            n_valid = np.maximum(self.count, 1)
            prior = (self._val * vf[:, :, None]).sum(axis=1) / n_valid[:, None]
            K = K * (vf[:, :, None] * vf[:, None, :])[:, None] + noise * vf[:, None, :, None]
            K = K + eye * (1.0 - vf)[:, None, :, None]                               # padded slots: identity
            resid = (self._val - prior[:, None, :]) * vf[:, :, None]
        Kinv = np.linalg.inv(K)                                                       # (B,2,L,L)
        alpha = (Kinv @ resid.transpose(0, 2, 1)[..., None])[..., 0]                 # (B,2,L)
        return prior, alpha, Kinv, vf

    def _axis_kernels(self, cx, cy, vf):
        """kx (B,2,N,L), ky (B,2,N,L): per-axis RBF factors (each carries one s)."""
        xs = np.asarray(cx, dtype=np.float64)[:, None] + self._offsets[None, :]      # (B,N)
        ys = np.asarray(cy, dtype=np.float64)[:, None] + self._offsets[None, :]
        l2 = self.length_scale ** 2
        dx = xs[:, None, :, None] - self._pos[:, None, None, :, 0]                   # (B,1,N,L)
        dy = ys[:, None, :, None] - self._pos[:, None, None, :, 1]
        s = self.signal_std[None, :, None, None]
        kx = s * np.exp(-0.5 * dx * dx / l2[None, :, None, None]) * vf[:, None, None, :]
        ky = s * np.exp(-0.5 * dy * dy / l2[None, :, None, None]) * vf[:, None, None, :]
        return kx, ky

    def predict(self, cx, cy, return_std: bool = True):
        """Mean and std grids (B, 2, N, N) centred on (cx, cy) (arrays of shape (B,))."""
        cx = np.broadcast_to(np.asarray(cx, dtype=np.float64), (self.n,))
        cy = np.broadcast_to(np.asarray(cy, dtype=np.float64), (self.n,))
        prior, alpha, Kinv, vf = self._solve()
        kx, ky = self._axis_kernels(cx, cy, vf)
        mean = prior[:, :, None, None] + (ky * alpha[:, :, None, :]) @ kx.transpose(0, 1, 3, 2)
        if not return_std:
            return mean, None
        N, L = self.config.grid_size, self.config.t_limit
        if self._use_pairs(N, L):
            red = self._variance_reduction(kx, ky, Kinv)
        else:
            # small grids: the direct (N^2, L) cross-covariance is cheaper than the pairs
            Ks = (ky[:, :, :, None, :] * kx[:, :, None, :, :]).reshape(self.n, 2, N * N, L)
            red = np.einsum("bcgs,bcgs->bcg", Ks @ Kinv, Ks).reshape(self.n, 2, N, N)
        var = self.signal_std[None, :, None, None] ** 2 - red
        std = np.sqrt(np.maximum(var, 0.0))
        return mean, std

    @staticmethod
    def _use_pairs(N: int, L: int) -> bool:
        """Pair products when the grid is large against the window (measured crossover ~N = L/3:
        64 x 64 at t_limit 55 is 2.5x faster with pairs, 16 x 16 at 55 slightly slower)."""
        return 3 * N >= L

    # bytes of pair factors (X and Y, both components) per block of windows
    _BLOCK_BYTES = 2 << 20

    def _variance_reduction(self, kx, ky, Kinv):
        """``diag(Ks K^-1 Ks^T)`` on the grid, (B, 2, N, N), from the pair factors (module docstring)."""
        B, _, N, L = kx.shape
        P = L * (L + 1) // 2
        starts, kc_index, kc_weight = self._pair_layout(L)
        # c_p K^-1[s, t] for the pairs in offset-major order (B, 2, P)
        kc = Kinv.reshape(B, 2, L * L)[..., kc_index] * kc_weight
        red = np.empty((B, 2, N, N))
        per_window = 2 * 2 * N * P * 8
        step = max(1, min(B, self._BLOCK_BYTES // per_window))
        # slots on the second-last axis so that each pair offset is one contiguous block
        kxT = np.ascontiguousarray(kx.swapaxes(-1, -2))                             # (B,2,L,N)
        kyT = np.ascontiguousarray(ky.swapaxes(-1, -2))
        xbuf, ybuf = self._pair_buffers((step, 2, P, N))
        for b0 in range(0, B, step):
            b1 = min(B, b0 + step)
            X, Y = xbuf[: b1 - b0], ybuf[: b1 - b0]
            ax, ay = kxT[b0:b1], kyT[b0:b1]
            for d in range(L):                       # pairs (s, s + d), s = 0 .. L-1-d
                blk = slice(starts[d], starts[d + 1])
                np.multiply(ax[:, :, : L - d], ax[:, :, d:], out=X[:, :, blk])
                np.multiply(ay[:, :, : L - d], ay[:, :, d:], out=Y[:, :, blk])
            np.multiply(Y, kc[b0:b1, :, :, None], out=Y)
            np.matmul(Y.swapaxes(-1, -2), X, out=red[b0:b1])
        return red

    def _pair_buffers(self, shape):
        """Two scratch arrays of ``shape`` kept between calls: fresh multi-MB arrays would
        cost page faults and kernel zeroing on every update."""
        bufs = self.__dict__.get("_pair_bufs")
        if bufs is None or bufs[0].shape != shape:
            bufs = self._pair_bufs = (np.empty(shape), np.empty(shape))
        return bufs

    def _pair_layout(self, L: int):
        """Offset-major pair ordering for L slots: (starts (L+1,), flat K index (P,), weight (P,))."""
        cache = self.__dict__.setdefault("_pair_cache", {})
        if L not in cache:
            lens = L - np.arange(L)
            starts = np.concatenate([[0], np.cumsum(lens)])
            s = np.concatenate([np.arange(L - d) for d in range(L)])
            d = np.repeat(np.arange(L), lens)
            weight = np.where(d == 0, 1.0, 2.0)
            cache[L] = (starts, s * L + s + d, weight)
        return cache[L]

    def local_gradients(self, cx, cy):
        """Spatial derivatives of the posterior mean at (cx, cy): (B, 2, 2) as d[c, axis].

        ``g[:, c, 0] = d v_c / dx``, ``g[:, c, 1] = d v_c / dy``.
        """
        cx = np.broadcast_to(np.asarray(cx, dtype=np.float64), (self.n,))
        cy = np.broadcast_to(np.asarray(cy, dtype=np.float64), (self.n,))
        prior, alpha, _, vf = self._solve()
        d = np.stack([cx, cy], -1)[:, None, :] - self._pos                          # (B,L,2)
        l2 = self.length_scale ** 2                                                  # (2,)
        k = (self.signal_std[None, :, None] ** 2 * np.exp(-0.5 * (d ** 2).sum(-1)[:, None, :] / l2[None, :, None])
             * vf[:, None, :])                                                       # (B,2,L)
        dk = -k[..., None] * d[:, None, :, :] / l2[None, :, None, None]              # (B,2,L,2)
        return (dk * alpha[..., None]).sum(axis=2)

    def grid_coordinates(self, cx, cy):
        """Cell-centre coordinates (xs (N,), ys (N,)) of the grid centred on (cx, cy)."""
        return float(cx) + self._offsets, float(cy) + self._offsets


def fit_hyperparameters(pos, val, init: GPRConfig, bounds=((1.0, 200.0), (1e-3, 2.0), (1e-4, 0.5))):
    """Marginal-likelihood fit of (length_scale, signal_std, noise_std) per component.

    scikit-learn's ``GaussianProcessRegressor`` on C(s^2) * RBF(l) + White(n^2)
    with the window mean removed, started from ``init``; ``bounds`` limit l (m),
    s and n (m/s).  Returns three (2,) arrays.
    """
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    out = np.empty((3, 2))
    (l_lo, l_hi), (s_lo, s_hi), (n_lo, n_hi) = bounds
    for c in range(2):
        y = val[:, c] - val[:, c].mean()
        kernel = (ConstantKernel(init.signal_std[c] ** 2, (s_lo ** 2, s_hi ** 2))
                  * RBF(init.length_scale[c], (l_lo, l_hi))
                  + WhiteKernel(init.noise_std[c] ** 2, (n_lo ** 2, n_hi ** 2)))
        k = GaussianProcessRegressor(kernel, optimizer="fmin_l_bfgs_b").fit(pos, y).kernel_
        out[:, c] = (k.k1.k2.length_scale, np.sqrt(k.k1.k1.constant_value), np.sqrt(k.k2.noise_level))
    return out[0], out[1], out[2]


class FlowReconstructor:
    """One sliding window: the form the GPR node and tests use (see module docstring).

    ``refit_every = K > 0`` re-fits the hyperparameters by marginal likelihood
    (:func:`fit_hyperparameters`) on the window every K samples once it is
    full; 0 (default) keeps the shipped fixed values, as the policy was trained.
    """

    def __init__(self, config: GPRConfig = GPRConfig(), refit_every: int = 0, **overrides):
        if overrides:
            config = GPRConfig(**{**asdict(config), **overrides})
        self._batch = BatchedFlowReconstructor(1, config)
        self.config = config
        self.refit_every = int(refit_every)
        self._added = 0

    length_scale = property(lambda self: self._batch.length_scale)
    signal_std = property(lambda self: self._batch.signal_std)
    noise_std = property(lambda self: self._batch.noise_std)
    t_limit = property(lambda self: self.config.t_limit)

    def __len__(self) -> int:
        return int(self._batch.count[0])

    def reset(self) -> None:
        self._batch.reset()

    def add(self, x: float, y: float, t: float, vx: float, vy: float) -> None:
        self._batch.add(x, y, t, vx, vy)
        self._added += 1
        if self.refit_every > 0 and self._added % self.refit_every == 0 and len(self) == self.t_limit:
            self.refit()

    def refit(self) -> None:
        """Re-fit the hyperparameters on the current window (see :func:`fit_hyperparameters`)."""
        pos, val, _ = self.window()
        l, s, n = fit_hyperparameters(pos, val, self.config)
        b = self._batch
        b.length_scale, b.signal_std, b.noise_std = l, s, n

    def window(self):
        return self._batch.window(0)

    def predict(self, cx: float, cy: float, return_std: bool = True):
        """(mean, std) arrays of shape (2, N, N); rows = y ascending, columns = x ascending."""
        mean, std = self._batch.predict([cx], [cy], return_std)
        return mean[0], (std[0] if std is not None else None)

    __call__ = predict

    def local_gradients(self, cx: float, cy: float) -> np.ndarray:
        return self._batch.local_gradients([cx], [cy])[0]

    def grid_coordinates(self, cx: float, cy: float):
        return self._batch.grid_coordinates(cx, cy)
