"""Root finding for the characteristic functions: fine scan of the real ω axis with brentq
(lossless problems), complex secant iteration, grid search of |D(λ)| in the complex plane and
continuation of a root in a homotopy parameter."""

from __future__ import annotations

import numpy as np
from scipy import optimize


def _scan_real_axis(fun, omega_max, n_modes, d_omega, omega_min=None):
    """Positive roots ω of a real function fun(ω) (vectorised): fine scan + brentq."""
    omega_min = d_omega * 1e-3 if omega_min is None else omega_min
    roots = []
    lo = omega_min
    while len(roots) < n_modes and lo < 50.0 * omega_max:
        grid = np.arange(lo, lo + omega_max, d_omega)
        vals = fun(grid)
        s = np.sign(vals)
        idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
        for i in idx:
            r = optimize.brentq(lambda w: float(fun(np.array([w]))[0]), grid[i], grid[i + 1],
                                xtol=1e-14, rtol=1e-14)
            if not roots or abs(r - roots[-1]) > 1e-9:
                roots.append(r)
            if len(roots) >= n_modes:
                break
        lo = grid[-1]
    return np.array(roots[:n_modes])


def _real_part_of_lossless(d):
    """D(iω) of a lossless problem is real or purely imaginary: return the non-trivial part."""
    return np.real(d) + np.imag(d)


def _secant(fun, z0, z1=None, tol=1e-13, maxiter=200):
    """Complex secant iteration on a scalar function fun(λ) (λ complex)."""
    z1 = z0 * (1.0 + 1e-6) + 1e-6 if z1 is None else z1
    f0, f1 = fun(z0), fun(z1)
    for _ in range(maxiter):
        if f1 == f0:
            break
        z2 = z1 - f1 * (z1 - z0) / (f1 - f0)
        z0, f0 = z1, f1
        z1, f1 = z2, fun(z2)
        if abs(z1 - z0) <= tol * max(abs(z1), 1.0):
            return z1
    # fall back on a 2-d real solve
    sol = optimize.root(lambda x: [fun(complex(*x)).real, fun(complex(*x)).imag], [z1.real, z1.imag],
                        method="hybr", options={"xtol": 1e-13})
    return complex(*sol.x)


def _scalar(fun):
    return lambda z: complex(fun(np.array([z]))[0])


def _grid_roots(det, sigma_range, omega_range, n_sigma=121, n_omega=601, normalise=None):
    """Roots of an entire function det(λ) (vectorised) in the box σ ∈ sigma_range,
    ω ∈ omega_range: local minima of |det| on a grid, refined by the complex secant."""
    sig = np.linspace(*sigma_range, n_sigma)
    om = np.linspace(*omega_range, n_omega)
    lam = sig[:, None] + 1j * om[None, :]
    vals = np.abs(det(lam.ravel())).reshape(lam.shape)
    if normalise is not None:
        vals = vals / np.abs(normalise(lam.ravel())).reshape(lam.shape)
    lv = np.log(vals + 1e-300)
    cand = []
    for i in range(1, n_sigma - 1):
        for j in range(1, n_omega - 1):
            c = lv[i, j]
            nb = lv[i - 1:i + 2, j - 1:j + 2]
            if c <= nb.min() and np.sum(nb == c) == 1:
                cand.append(lam[i, j])
    f = _scalar(det)
    hs = (sig[1] - sig[0]) + 1j * (om[1] - om[0])
    roots = []
    for z in cand:
        r = _secant(f, z, z + 0.3 * hs)
        if not (sigma_range[0] - 0.1 <= r.real <= sigma_range[1] + 0.1
                and omega_range[0] <= r.imag <= omega_range[1]):
            continue
        fr, fn = abs(f(r)), abs(f(r + hs))
        if not fr <= 1e-6 * fn:      # the secant did not land on a zero
            continue
        if all(abs(r - q) > 1e-6 * max(1.0, abs(r)) for q in roots):
            roots.append(r)
    return np.array(sorted(roots, key=lambda z: z.imag))


def _continue_root(d_of_t, lam0, steps=20):
    """Follow the root of d(λ, t) from t = 0 (λ0) to t = 1."""
    lam = complex(lam0)
    prev = None
    for t in np.linspace(0.0, 1.0, steps + 1)[1:]:
        guess = lam if prev is None else 2 * lam - prev
        new = _secant(_scalar(lambda z, t=t: d_of_t(z, t)), guess, guess * (1 + 1e-4) + 1e-4j)
        prev, lam = lam, new
    return lam
