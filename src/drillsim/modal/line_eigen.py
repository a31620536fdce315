"""Eigen-analysis of the coupled lines (a LineSystem): eigenvalues with the energy share of
each field group, band sweeps, the torsional mode, Richardson extrapolation to h → 0 across
grids (coupled_line_stability) and the energy bound on |Re λ|."""

from __future__ import annotations

import numpy as np

from drillsim.modal.common import _steady
from drillsim.modal.line_system import coupled_line_system
from drillsim.modal.results import LineModes, LineStability


def _energy_fractions(sys_, vecs):
    """Share of each field group in Re vᴴEv (E has no entries between the groups)."""
    ev = sys_.E @ vecs
    dens = np.real(np.conj(vecs) * ev)
    out = np.zeros((vecs.shape[1], 3))
    for g, name in enumerate(LineModes.GROUPS):
        out[:, g] = np.abs(dens[sys_.energy_blocks[name]].sum(axis=0))
    tot = out.sum(axis=1, keepdims=True)
    return out / np.where(tot > 0, tot, 1.0)


def _energy_shares(sys_, vecs):
    """Share of each part of LineModes.SHARES in Re vᴴEv (absolute row sums: the wall's
    pipe–annulus compliance couples the two conduits' rows)."""
    ev = sys_.E @ vecs
    dens = np.real(np.conj(vecs) * ev)
    out = np.zeros((vecs.shape[1], len(LineModes.SHARES)))
    for g, name in enumerate(LineModes.SHARES):
        out[:, g] = np.abs(dens[sys_.energy_blocks[name]].sum(axis=0))
    tot = out.sum(axis=1, keepdims=True)
    return out / np.where(tot > 0, tot, 1.0)


def line_modes(sys_, sigma=None, k=8, omega_max=None, vectors=True) -> LineModes:
    """Finite eigenvalues λ of E dx/dt = A x.

    sigma None: all of them (dense scipy.linalg.eig of the pencil (A, E); the infinite ones of
    the algebraic rows dropped), with Im λ ≥ 0 and Im λ ≤ omega_max if given.
    sigma complex: the k nearest to sigma by shift-invert Arnoldi, (A − σE)⁻¹E (sparse LU),
    λ = σ + 1/μ.
    """
    from scipy import linalg as sla
    from scipy.sparse import linalg as spla
    if sigma is None:
        # eliminate the algebraic unknowns (zero rows of E), then a standard eigenproblem
        # of E_dd⁻¹ (A_dd − A_da A_aa⁻¹ A_ad): its eigenvalues are the finite ones of the pencil
        Ad, Ed = sys_.A.toarray(), sys_.E.toarray()
        dyn = np.abs(Ed).sum(axis=1) > 0
        alg = ~dyn
        a_dd, a_da = Ad[np.ix_(dyn, dyn)], Ad[np.ix_(dyn, alg)]
        a_ad, a_aa = Ad[np.ix_(alg, dyn)], Ad[np.ix_(alg, alg)]
        red = a_dd - a_da @ np.linalg.solve(a_aa, a_ad)
        red = np.linalg.solve(Ed[np.ix_(dyn, dyn)], red)
        if vectors:
            w, vd = sla.eig(red)
            v = np.zeros((Ad.shape[0], vd.shape[1]), dtype=complex)
            v[dyn] = vd
            v[alg] = -np.linalg.solve(a_aa, a_ad @ vd)
        else:
            w, v = sla.eigvals(red), None
        keep = np.isfinite(w) & (np.abs(w) < 1e12)
        keep &= np.imag(w) >= -1e-9
        if omega_max is not None:
            keep &= np.imag(w) <= omega_max
        w = w[keep]
        v = v[:, keep] if v is not None else None
    else:
        sigma = complex(sigma)
        M = (sys_.A - sigma * sys_.E).tocsc().astype(complex)
        lu = spla.splu(M)
        Ec = sys_.E.astype(complex)
        op = spla.LinearOperator(M.shape, matvec=lambda x: lu.solve(Ec @ x), dtype=complex)
        mu, v = spla.eigs(op, k=k, which="LM", tol=1e-12)
        w = sigma + 1.0 / mu
    order = np.argsort(np.imag(w))
    w = w[order]
    frac = _energy_fractions(sys_, v[:, order]) if v is not None else np.full((len(w), 3), np.nan)
    shares = (_energy_shares(sys_, v[:, order]) if v is not None and "rotor" in sys_.energy_blocks
              else None)
    return LineModes(w, frac, sys_.h, "coupled lines", shares)


def line_torsional_mode(sys_, guess):
    """The first torsional mode of a LineSystem: among the eigenvalues nearest the guess, the
    one whose energy is mostly torsional (returns (λ, fractions))."""
    modes = line_modes(sys_, sigma=guess, k=6)
    tors = modes.fractions[:, 2]
    dist = np.abs(modes.eigenvalues - guess)
    # torsional share first, then nearness
    i = int(np.argmax(tors - 1e-3 * dist / max(abs(guess), 1.0)))
    return modes.eigenvalues[i], modes.fractions[i]


def richardson(values, hs, order=2):
    """Extrapolate λ(h) → h = 0 from the two finest of the given grids (error ∝ h^order)."""
    values = list(values)
    hs = list(hs)
    i = int(np.argsort(hs)[0])
    j = int(np.argsort(hs)[1])
    r = (hs[j] / hs[i]) ** order
    return (r * values[i] - values[j]) / (r - 1.0)


def line_modes_in_band(sys_, omega_range=(1.0, 6.0), sigma_min=-1.0, k=16) -> LineModes:
    """Every eigenvalue with ω_min ≤ Im λ ≤ ω_max and Re λ ≥ sigma_min, by shift-invert sweeps
    along the band (shifts spaced so that the k nearest of each overlap the next)."""
    lo, hi = omega_range
    found, fracs, shares = [], [], []
    w = lo
    while True:
        md = line_modes(sys_, sigma=0.0 + 1j * w, k=k)
        for i, (lam, f) in enumerate(zip(md.eigenvalues, md.fractions)):
            if lo <= lam.imag <= hi and lam.real >= sigma_min and \
                    all(abs(lam - q) > 1e-7 * max(1.0, abs(lam)) for q in found):
                found.append(lam)
                fracs.append(f)
                if md.shares is not None:
                    shares.append(md.shares[i])
        reach = np.max(np.abs(md.eigenvalues - 1j * w))
        if w >= hi:
            break
        w = min(hi, w + max(0.6 * reach, 0.05))
    order = np.argsort(np.imag(found))
    by_part = np.array(shares).reshape(-1, len(LineModes.SHARES))[order] if len(shares) == len(found) else None
    return LineModes(np.array(found)[order], np.array(fracs).reshape(-1, 3)[order], sys_.h,
                     "coupled lines, band", by_part)


def coupled_line_stability(steady, omega_range=(1.0, 6.0), hs=(10.0, 5.0), sigma_min=-1.0,
                           **options) -> LineStability:
    """The modes of coupled_line_system in a band of the complex plane on the grids hs,
    matched across grids by nearness and extrapolated (second order) to h → 0."""
    steady = _steady(steady)
    hs = sorted(hs)
    grids = {h: line_modes_in_band(coupled_line_system(steady, h, **options), omega_range,
                                   sigma_min) for h in hs}
    fine = grids[hs[0]]
    by_grid = {hs[0]: fine.eigenvalues.copy()}
    for h in hs[1:]:
        # the coarse grids searched a little wider, so that a mode near the box edge still matches
        wide = line_modes_in_band(coupled_line_system(steady, h, **options),
                                  (omega_range[0] * 0.9, omega_range[1] * 1.1), sigma_min - 0.2)
        ev = wide.eigenvalues
        by_grid[h] = np.array([ev[np.argmin(np.abs(ev - lam))] for lam in fine.eigenvalues])
    if len(hs) >= 2:
        ext = np.array([richardson([by_grid[h][i] for h in hs[:2]], hs[:2])
                        for i in range(len(fine.eigenvalues))])
    else:
        ext = fine.eigenvalues.copy()
    return LineStability(LineModes(ext, fine.fractions, 0.0, "coupled lines, extrapolated", fine.shares),
                         by_grid, dict(options))


def energy_bounds(sys_):
    """A bound on |Re λ| of every finite eigenvalue from the energy inner product.

    With the algebraic unknowns eliminated, E_dd ẋ = A_red x. E_dd is block diagonal (1×1, and
    2×2 for the wall-coupled pair p_i, p_o of a centre), so W = E_dd^(−1/2) is cheap and
    S = W A_red W is similar to E_dd⁻¹A_red. Its field of values contains every eigenvalue:
    |Re λ| ≤ ‖H‖₂ ≤ ‖H‖_F with H = (S + Sᵀ)/2, the rate of change of the energy ½xᵀEx.
    A conservative system (every coupling reciprocal, lossless ends) has S skew, H = 0 to
    round-off on every grid. Returns (‖H‖_F, ‖H‖_F/‖S‖_F).
    """
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    E, A = sys_.E.tocsr(), sys_.A.tocsr()
    diag_abs = np.asarray(abs(E).sum(axis=1)).ravel()
    dyn = np.nonzero(diag_abs > 0)[0]
    alg = np.nonzero(diag_abs == 0)[0]
    a_dd = A[dyn][:, dyn]
    a_da = A[dyn][:, alg].toarray()
    a_ad = A[alg][:, dyn].toarray()
    a_aa = A[alg][:, alg].toarray()
    red = a_dd - sparse.csr_matrix(a_da @ np.linalg.solve(a_aa, a_ad))
    e_dd = E[dyn][:, dyn]
    ncomp, lab = connected_components(e_dd, directed=False)
    rows, cols, vals = [], [], []
    order = np.argsort(lab, kind="stable")
    bounds = np.r_[0, np.cumsum(np.bincount(lab, minlength=ncomp))]
    for c in range(ncomp):
        idx = order[bounds[c]:bounds[c + 1]]
        blk = e_dd[idx][:, idx].toarray()
        w, v = np.linalg.eigh(0.5 * (blk + blk.T))
        inv_sqrt = (v / np.sqrt(w)) @ v.T
        for a, ia in enumerate(idx):
            for b, ib in enumerate(idx):
                rows.append(ia), cols.append(ib), vals.append(inv_sqrt[a, b])
    W = sparse.csr_matrix((vals, (rows, cols)), shape=e_dd.shape)
    S = W @ red @ W
    H = 0.5 * (S + S.T)
    hn = float(sparse.linalg.norm(H))
    return hn, hn / float(sparse.linalg.norm(S))
