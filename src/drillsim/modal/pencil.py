"""The solver's modes read from a run: a matrix pencil (Hua–Sarkar) fitted to a sampled signal
gives the poles λ = σ + iω and amplitudes of the damped exponentials it is a sum of. Plain numpy;
what the coupled lines predict is checked against it (tests, scripts/solver_pencil.py)."""

import numpy as np


def matrix_pencil(t, x, t0=2.0, t1=None, dt=0.05, order=40):
    """[(λ, |amplitude|)] of x(t) resampled every dt over [t0, t1] (default: to the end), its
    mean removed, with `order` singular vectors; only oscillating poles (Im λ > 0.3 1/s)."""
    t1 = t[-1] if t1 is None else t1
    tt = np.arange(t0, t1, dt)
    y = np.interp(tt, t, x)
    y = y - y.mean()
    n = len(y)
    lp = n // 2
    hank = np.array([y[i:i + lp + 1] for i in range(n - lp)])
    _u, _s, vh = np.linalg.svd(hank, full_matrices=False)
    v = vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    lam = np.log(z.astype(complex)) / dt
    amp = np.linalg.lstsq(np.vander(z, n, increasing=True).T, y.astype(complex), rcond=None)[0]
    return [(l_, abs(a)) for l_, a in zip(lam, amp) if l_.imag > 0.3]
