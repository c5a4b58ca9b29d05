"""Tests for bayesmap.forward.design: the design matrix A(beta) = W B(beta).

The main oracle is a brute-force integrator written straight from
``shared/CONVENTIONS.md`` with scipy only (no bayesmap function is used inside it):

* orientation R(t) = R_y(beta) R_z(2 pi (t - t0) / P) from ``scipy.spatial.transform``;
* the visible sky hemisphere v_x > 0 is integrated with Gauss-Legendre in u = v_x on
  [0, 1] times a uniform rule in the azimuth psi around +x (dOmega = du dpsi);
* a sky direction v shows the body direction n = R^{-1} v, whose intensity comes from the
  real harmonics built from ``scipy.special.sph_harm_y``;
* F = (1/pi) int I mu dOmega, X = (1/pi) int I mu v_y dOmega, Y = (1/pi) int I mu v_z dOmega.

For a band-limited map every integrand is, after the azimuthal sum, a polynomial in u
of degree <= L + 3, so the rule below is exact up to rounding.
"""

from __future__ import annotations

from functools import cache

import _oracles
import numpy as np
import pytest
from _oracles import oracle_design

import bayesmap as bm

BETAS = (0.0, 0.3, 0.9, np.pi / 2, -0.6)
PERIOD = 1.37
T0 = 0.41
# Random, non-uniform epochs over several rotations (fixed so the oracle can be cached).
TIMES = np.sort(np.random.default_rng(7).uniform(-3.0, 7.0, 13))


# --------------------------------------------------------------------------- oracle
@cache
def cached_oracle(L: int, beta: float) -> dict[str, np.ndarray]:
    return oracle_design(L, beta, TIMES, PERIOD, T0)


def rel_err(got: np.ndarray, ref: np.ndarray) -> float:
    """max |got - ref| / max |ref|."""
    return float(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))


def oracle_real_to_complex(a: np.ndarray) -> np.ndarray:
    """Complex coefficients s with sum s_lm Y_lm = sum a_lm R_lm, from the CONVENTIONS basis."""
    L = round(np.sqrt(a.size)) - 1
    pos = {lm: i for i, lm in enumerate(_oracles.lm_list(L))}
    s = np.zeros(a.size, dtype=complex)
    for (l, m), i in pos.items():
        if m == 0:
            s[i] = a[i]
        elif m > 0:
            ap, an = a[i], a[pos[(l, -m)]]
            # R_{l,m} = sqrt2 (-1)^m Re Y_l^m, R_{l,-m} = sqrt2 (-1)^m Im Y_l^m,
            # Y_l^{-m} = (-1)^m conj Y_l^m
            s[i] = (-1.0) ** m * (ap - 1j * an) / _oracles.SQRT2
            s[pos[(l, -m)]] = (ap + 1j * an) / _oracles.SQRT2
    return s


def degrees(L: int) -> tuple[np.ndarray, np.ndarray]:
    lm = np.array(_oracles.lm_list(L))
    return lm[:, 0], lm[:, 1]


# --------------------------------------------------------------- oracle self-checks
def test_oracle_uniform_and_dipole_are_analytic():
    """The oracle itself reproduces two closed forms (so it is not wrong in the same way)."""
    L = 3
    times = np.array([0.0, 0.3, 1.7])
    for beta in (0.0, 0.4, -1.0, np.pi / 2):
        A = oracle_design(L, beta, times, 1.0, 0.0)
        uniform = np.zeros((L + 1) ** 2)
        uniform[0] = np.sqrt(4 * np.pi)
        np.testing.assert_allclose(A["flux"] @ uniform, 1.0, atol=1e-14)
        np.testing.assert_allclose(A["x"] @ uniform, 0.0, atol=1e-14)
        np.testing.assert_allclose(A["y"] @ uniform, 0.0, atol=1e-14)
        # I = n_z (coefficient sqrt(4 pi / 3) on R_10): the spin axis is seen at
        # R_y(beta) z = (sin beta, 0, cos beta), so F = 2/3 sin beta, X = 0, Y = cos(beta)/4.
        dipole = np.zeros((L + 1) ** 2)
        dipole[2] = np.sqrt(4 * np.pi / 3)
        np.testing.assert_allclose(A["flux"] @ dipole, 2 / 3 * np.sin(beta), atol=1e-14)
        np.testing.assert_allclose(A["x"] @ dipole, 0.0, atol=1e-14)
        np.testing.assert_allclose(A["y"] @ dipole, np.cos(beta) / 4, atol=1e-14)


def test_dipole_closed_form():
    times = np.array([-0.2, 0.0, 0.55, 2.9])
    L = 4
    dipole = np.zeros((L + 1) ** 2)
    dipole[2] = np.sqrt(4 * np.pi / 3)
    for beta in (-0.6, 0.0, 0.3, 1.1, np.pi / 2):
        X, Y = np.split(bm.design_matrix(L, beta, times, 1.3, 0.2) @ dipole, 2)
        F = bm.design_matrix(L, beta, times, 1.3, 0.2, kind="photometry") @ dipole
        np.testing.assert_allclose(F, 2 / 3 * np.sin(beta), atol=1e-14)
        np.testing.assert_allclose(X, 0.0, atol=1e-14)
        np.testing.assert_allclose(Y, np.cos(beta) / 4, atol=1e-14)


# ------------------------------------------------------------------ main oracle test
@pytest.mark.parametrize("L", [5, 8])
@pytest.mark.parametrize("beta", BETAS)
def test_design_matrix_matches_brute_force(L, beta, rng):
    ref = cached_oracle(L, beta)
    A = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="astrometry")
    F = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="photometry")
    N = TIMES.size
    assert A.shape == (2 * N, (L + 1) ** 2)
    assert F.shape == (N, (L + 1) ** 2)
    # whole matrices, column by column
    assert rel_err(A[:N], ref["x"]) <= 1e-9
    assert rel_err(A[N:], ref["y"]) <= 1e-9
    assert rel_err(F, ref["flux"]) <= 1e-9
    # random band-limited maps
    for _ in range(3):
        a = rng.normal(size=(L + 1) ** 2)
        X, Y = np.split(A @ a, 2)
        assert rel_err(X, ref["x"] @ a) <= 1e-9
        assert rel_err(Y, ref["y"] @ a) <= 1e-9
        assert rel_err(F @ a, ref["flux"] @ a) <= 1e-9


@pytest.mark.parametrize("kind", ["x", "y", "flux"])
def test_single_channel_kinds_match_oracle(kind):
    L, beta = 5, 0.3
    got = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind=kind)
    assert rel_err(got, cached_oracle(L, beta)[kind]) <= 1e-9


@pytest.mark.parametrize("beta", [0.0, 0.3, -0.6, 1.2, np.pi / 2])
def test_uniform_map_has_unit_flux_and_no_photocentre(beta):
    L = 6
    a = np.zeros((L + 1) ** 2)
    a[0] = np.sqrt(4 * np.pi)
    X, Y = np.split(bm.design_matrix(L, beta, TIMES, PERIOD, T0) @ a, 2)
    F = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="photometry") @ a
    np.testing.assert_allclose(F, 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(X, 0.0, atol=1e-15)
    np.testing.assert_allclose(Y, 0.0, atol=1e-15)


# ------------------------------------------------------------------------ gradients
@pytest.mark.parametrize("kind", ["astrometry", "photometry"])
@pytest.mark.parametrize("beta", [-0.6, 0.0, 0.3, 1.2])
def test_gradient_matches_central_differences(kind, beta):
    L, h = 6, 1e-6
    G = bm.forward.design_matrix_gradient(L, beta, TIMES, PERIOD, T0, kind=kind)
    fd = (bm.design_matrix(L, beta + h, TIMES, PERIOD, T0, kind=kind)
          - bm.design_matrix(L, beta - h, TIMES, PERIOD, T0, kind=kind)) / (2 * h)
    assert G.shape == fd.shape
    assert np.max(np.abs(G - fd)) <= 1e-7 * np.max(np.abs(fd))


def test_gradient_matches_oracle_differences():
    """Central differences of the brute-force oracle (independent of the package)."""
    L, beta, h = 4, 0.7, 1e-5
    times = TIMES[:6]
    G = bm.forward.design_matrix_gradient(L, beta, times, PERIOD, T0, kind="astrometry")
    up, dn = (oracle_design(L, beta + h, times, PERIOD, T0),
              oracle_design(L, beta - h, times, PERIOD, T0))
    fd = np.vstack([(up["x"] - dn["x"]) / (2 * h), (up["y"] - dn["y"]) / (2 * h)])
    assert np.max(np.abs(G - fd)) <= 1e-8 * np.max(np.abs(fd))


# ---------------------------------------------------------------- vectorised betas
@pytest.mark.parametrize("kind", ["astrometry", "photometry"])
def test_array_of_betas_equals_separate_calls(kind):
    L = 5
    betas = np.array([-1.2, -0.1, 0.0, 0.8, np.pi / 2])
    stacked = bm.design_matrix(L, betas, TIMES, PERIOD, T0, kind=kind)
    grads = bm.forward.design_matrix_gradient(L, betas, TIMES, PERIOD, T0, kind=kind)
    assert stacked.shape[0] == betas.size
    for k, b in enumerate(betas):
        np.testing.assert_allclose(stacked[k], bm.design_matrix(L, b, TIMES, PERIOD, T0, kind=kind),
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(
            grads[k], bm.forward.design_matrix_gradient(L, b, TIMES, PERIOD, T0, kind=kind),
            rtol=0, atol=1e-14)


# --------------------------------------------------------------- factorised forms
def test_factorized_reproduces_design_matrix():
    L, beta = 6, 0.45
    W, B = bm.forward.factorized(L, beta, TIMES, PERIOD, T0, kind="astrometry")
    ph = 2 * np.pi * (TIMES - T0) / PERIOD
    W_ref = np.ones((TIMES.size, 2 * L + 1))
    for f in range(1, L + 1):
        W_ref[:, 2 * f - 1] = np.cos(f * ph)
        W_ref[:, 2 * f] = np.sin(f * ph)
    np.testing.assert_allclose(W, W_ref, rtol=0, atol=1e-13)
    A = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="astrometry")
    np.testing.assert_allclose(np.vstack([W @ B[0], W @ B[1]]), A, rtol=0, atol=1e-14)
    Wf, Bf = bm.forward.factorized(L, beta, TIMES, PERIOD, T0, kind="photometry")
    np.testing.assert_allclose(Wf @ Bf[0],
                               bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="photometry"),
                               rtol=0, atol=1e-14)


@pytest.mark.parametrize("beta", [0.0, 0.3, -0.6, np.pi / 2])
def test_complex_form_equals_real_design_matrix(beta, rng):
    L = 6
    Wc = bm.forward.complex_sinusoids(TIMES, L, PERIOD, T0)
    ph = 2 * np.pi * (TIMES - T0) / PERIOD
    np.testing.assert_allclose(Wc, np.exp(-1j * ph[:, None] * np.arange(-L, L + 1)),
                               rtol=0, atol=1e-13)
    a = rng.normal(size=(L + 1) ** 2)
    s = oracle_real_to_complex(a)
    A = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="astrometry")
    F = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="photometry")
    X, Y = np.split(A @ a, 2)
    for ch, real in (("x", X), ("y", Y), ("flux", F @ a)):
        Bc = bm.forward.complex_sensitivity(L, beta, ch)
        assert Bc.shape == (2 * L + 1, (L + 1) ** 2)
        model = Wc @ Bc @ s
        scale = np.max(np.abs(real))
        assert np.max(np.abs(model.imag)) <= 1e-13 * scale
        assert np.max(np.abs(model.real - real)) <= 1e-13 * scale


def test_complex_form_against_oracle(rng):
    L, beta = 5, 0.9
    ref = cached_oracle(L, beta)
    a = rng.normal(size=(L + 1) ** 2)
    s = oracle_real_to_complex(a)
    Wc = bm.forward.complex_sinusoids(TIMES, L, PERIOD, T0)
    for ch in ("x", "y", "flux"):
        model = Wc @ bm.forward.complex_sensitivity(L, beta, ch) @ s
        assert rel_err(model, ref[ch] @ a) <= 1e-9


def test_complex_sensitivity_is_block_sparse_by_order():
    """Column (l, m) of B^h only fills the row of frequency m."""
    L = 5
    _, m = degrees(L)
    for ch in ("x", "y", "flux"):
        Bc = bm.forward.complex_sensitivity(L, 0.7, ch)
        rows = np.arange(-L, L + 1)
        mask = rows[:, None] != m[None, :]
        assert np.all(Bc[mask] == 0)


def test_projected_design_scan_angle(rng):
    L, beta = 6, -0.6
    psi = rng.uniform(0, 2 * np.pi, TIMES.size)
    proj = np.column_stack([np.sin(psi), np.cos(psi), np.zeros_like(psi)])
    P = bm.forward.projected_design(L, beta, TIMES, proj, PERIOD, T0)
    A = bm.design_matrix(L, beta, TIMES, PERIOD, T0)
    N = TIMES.size
    expected = np.sin(psi)[:, None] * A[:N] + np.cos(psi)[:, None] * A[N:]
    assert P.shape == (N, (L + 1) ** 2)
    np.testing.assert_allclose(P, expected, rtol=0, atol=1e-14)


def test_projected_design_general_weights_against_oracle(rng):
    L, beta = 5, 0.3
    proj = rng.normal(size=(TIMES.size, 3))
    ref = cached_oracle(L, beta)
    expected = proj[:, :1] * ref["x"] + proj[:, 1:2] * ref["y"] + proj[:, 2:] * ref["flux"]
    assert rel_err(bm.forward.projected_design(L, beta, TIMES, proj, PERIOD, T0), expected) <= 1e-9


# ----------------------------------------------------------------- selection rules
@pytest.mark.parametrize("L,N", [(4, 9), (4, 13), (7, 15), (7, 40)])
def test_complex_sinusoids_orthogonal_on_uniform_full_rotation(L, N):
    period, t0 = 2.3, -0.4
    t = t0 + period * np.arange(N) / N
    W = bm.forward.complex_sinusoids(t, L, period, t0)
    np.testing.assert_allclose(W.conj().T @ W, N * np.eye(2 * L + 1), rtol=0, atol=1e-11 * N)


def test_complex_sinusoids_not_orthogonal_when_undersampled():
    """Control: with N = 2L the sampled frequencies -L and +L alias, so W^H W != N I."""
    L, N = 4, 8
    t = np.arange(N) / N
    W = bm.forward.complex_sinusoids(t, L)
    assert np.max(np.abs(W.conj().T @ W - N * np.eye(2 * L + 1))) > 1.0


def test_equator_on_orders_seen_by_x_and_y():
    """beta = 0: X sees odd |m| and Y even |m| -- except at l = 2, where X sees |m| = 2 and
    Y |m| = 1.

    (Y_2^{+-2} ~ sin^2(theta) sin(2 phi) correlates with mu * y = sin^2(theta) sin(phi) cos(phi),
    so X sees an even order at l = 2; likewise Y sees Y_2^{+-1} ~ sin(theta) cos(theta) cos(phi).)
    """
    L = 8
    l, m = degrees(L)
    A = bm.design_matrix(L, 0.0, TIMES, PERIOD, T0)
    N = TIMES.size
    colmax_x = np.max(np.abs(A[:N]), axis=0)
    colmax_y = np.max(np.abs(A[N:]), axis=0)
    scale = max(colmax_x.max(), colmax_y.max())
    am = np.abs(m)
    odd_l = l % 2 == 1
    sees_x = (odd_l & (am % 2 == 1)) | ((l == 2) & (am == 2))
    sees_y = (odd_l & (am % 2 == 0)) | ((l == 2) & (am == 1))
    assert np.all(colmax_x[~sees_x] <= 1e-14 * scale)
    assert np.all(colmax_y[~sees_y] <= 1e-14 * scale)
    assert np.all(colmax_x[sees_x] > 1e-4 * scale)
    assert np.all(colmax_y[sees_y] > 1e-4 * scale)
    # For l != 2 the rule is exactly "X odd m, Y even m".
    not2 = l != 2
    assert np.all(colmax_x[not2 & (am % 2 == 0)] <= 1e-14 * scale)
    assert np.all(colmax_y[not2 & (am % 2 == 1)] <= 1e-14 * scale)
    # The l = 2 exceptions are physical: the brute-force oracle sees them too.
    ref = cached_oracle(8, 0.0)
    i22 = [4 + 2 + 2, 4 + 2 - 2]
    i21 = [4 + 2 + 1, 4 + 2 - 1]
    assert np.max(np.abs(ref["x"][:, i22])) > 1e-2
    assert np.max(np.abs(ref["y"][:, i21])) > 1e-2


@pytest.mark.parametrize("L", [4, 7])
def test_pole_on_photocentre_is_circular(L, rng):
    period, t0 = 1.9, 0.3
    t = np.sort(rng.uniform(-2, 5, 17))
    A = bm.design_matrix(L, np.pi / 2, t, period, t0)
    A_q = bm.design_matrix(L, np.pi / 2, t + period / 4, period, t0)
    for _ in range(3):
        a = rng.normal(size=(L + 1) ** 2)
        X, Y = np.split(A @ a, 2)
        Xq, Yq = np.split(A_q @ a, 2)
        scale = np.max(np.abs(np.concatenate([X, Y])))
        assert scale > 1e-3
        # Pole-on the star spins right-handed about the line of sight (+x), so the
        # photocentre turns counter-clockwise: a quarter period later X = -Y, Y = X.
        np.testing.assert_allclose(Xq, -Y, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(Yq, X, rtol=0, atol=1e-13 * scale)
        r2 = X**2 + Y**2
        assert np.ptp(r2) <= 1e-13 * scale**2
        # equal amplitudes of X and Y over a rotation
        tt = t0 + period * np.arange(32) / 32
        Xu, Yu = np.split(bm.design_matrix(L, np.pi / 2, tt, period, t0) @ a, 2)
        assert np.ptp(Xu) == pytest.approx(np.ptp(Yu), rel=1e-2)
        np.testing.assert_allclose(np.sqrt(np.mean(Xu**2)), np.sqrt(np.mean(Yu**2)), rtol=1e-12)


def test_pole_on_circle_sign_agrees_with_oracle():
    ref = cached_oracle(5, np.pi / 2)
    ref_q = oracle_design(5, np.pi / 2, TIMES + PERIOD / 4, PERIOD, T0)
    np.testing.assert_allclose(ref_q["x"], -ref["y"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(ref_q["y"], ref["x"], rtol=0, atol=1e-13)


def test_pole_on_photometry_is_constant(rng):
    L = 8
    F = bm.design_matrix(L, np.pi / 2, TIMES, PERIOD, T0, kind="photometry")
    for _ in range(3):
        f = F @ rng.normal(size=(L + 1) ** 2)
        assert np.ptp(f) <= 1e-13 * np.max(np.abs(f))
    # and not constant just off the pole
    f = (bm.design_matrix(L, np.pi / 2 - 0.2, TIMES, PERIOD, T0, kind="photometry")
         @ rng.normal(size=81))
    assert np.ptp(f) > 1e-3


@pytest.mark.parametrize("beta", [0.0, 0.3, -0.6, 1.0, np.pi / 2])
def test_degree_selection_rules_in_design_matrix(beta):
    """Astrometry is blind to even l > 2, photometry to odd l > 1, at any beta."""
    L = 8
    l, _ = degrees(L)
    A = bm.design_matrix(L, beta, TIMES, PERIOD, T0)
    F = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="photometry")
    blind_a = (l % 2 == 0) & (l > 2)
    blind_f = (l % 2 == 1) & (l > 1)
    assert np.max(np.abs(A[:, blind_a])) <= 1e-14 * np.max(np.abs(A))
    assert np.max(np.abs(F[:, blind_f])) <= 1e-14 * np.max(np.abs(F))
    # the complementary degrees are seen
    assert np.max(np.abs(A[:, (l % 2 == 1) & (l > 2)])) > 1e-3
    assert np.max(np.abs(F[:, (l % 2 == 0) & (l > 0)])) > 1e-3


@pytest.mark.parametrize("beta", [0.0, 0.3, np.pi / 2])
def test_degree_selection_rules_are_exact_zeros_in_design_matrix(beta):
    """(Found while writing this suite: these columns were ~1e-17, not 0.0; fixed in 7e2f53e.)"""
    L = 8
    l, _ = degrees(L)
    A = bm.design_matrix(L, beta, TIMES, PERIOD, T0)
    F = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="photometry")
    assert np.all(A[:, (l % 2 == 0) & (l > 2)] == 0.0)
    assert np.all(F[:, (l % 2 == 1) & (l > 1)] == 0.0)


# ------------------------------------------------------------------------ bad input
def test_negative_L_raises():
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.design_matrix(-1, 0.3, TIMES)


def test_non_integer_L_raises():
    with pytest.raises(ValueError, match="integer"):
        bm.design_matrix(2.5, 0.3, TIMES)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_times_raise(bad):
    t = TIMES.copy()
    t[3] = bad
    with pytest.raises(ValueError, match="finite"):
        bm.design_matrix(3, 0.3, t)


def test_empty_times_raise():
    with pytest.raises(ValueError, match="at least one epoch"):
        bm.design_matrix(3, 0.3, np.array([]))


@pytest.mark.parametrize("period", [0.0, -1.0, np.nan])
def test_non_positive_period_raises(period):
    with pytest.raises(ValueError, match="period"):
        bm.design_matrix(3, 0.3, TIMES, period=period)


@pytest.mark.parametrize("beta", [1.6, -1.6, 3.0, np.array([0.1, 2.0])])
def test_beta_outside_range_raises(beta):
    with pytest.raises(ValueError, match="beta"):
        bm.design_matrix(3, beta, TIMES)


def test_unknown_kind_raises():
    with pytest.raises(ValueError, match="kind"):
        bm.design_matrix(3, 0.3, TIMES, kind="spectroscopy")
    with pytest.raises(ValueError, match="kind"):
        bm.forward.design_matrix_gradient(3, 0.3, TIMES, kind="joint")


@pytest.mark.parametrize("shape", [(13, 2), (12, 3), (3, 13), (13,)])
def test_projection_of_wrong_shape_raises(shape):
    with pytest.raises(ValueError, match="projection"):
        bm.forward.projected_design(3, 0.3, TIMES, np.ones(shape))


# ---------------------------------------------------------------- observables (no design matrix)
SKY_KW = {"celestial": {"position_angle": 2.1}, "along_scan": {"position_angle": 5.9}}


@pytest.mark.parametrize("kind", ["astrometry", "photometry", "x", "y", "flux", "celestial",
                                  "along_scan"])
@pytest.mark.parametrize("law", [(), (0.45,), (0.3, 0.25)])
@pytest.mark.parametrize("L", [0, 1, 4, 10])
def test_observables_equal_design_matrix_times_coeffs(rng, kind, law, L) -> None:
    s = rng.normal(size=(L + 1) ** 2)
    t = np.sort(rng.uniform(-4.0, 9.0, 41))
    kw = dict(SKY_KW.get(kind, {}))
    if kind == "along_scan":
        kw["scan_angle"] = rng.uniform(-2 * np.pi, 2 * np.pi, t.size)
    for beta in (0.37, np.array([-np.pi / 2, -0.8, 0.0, 0.6, np.pi / 2])):
        want = bm.design_matrix(L, beta, t, PERIOD, T0, kind, limb_darkening=law, **kw) @ s
        got = bm.observables(s, beta, t, PERIOD, T0, kind=kind, limb_darkening=law, **kw)
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0,
                                   atol=1e-12 * max(1.0, float(np.max(np.abs(want)))))


def test_observables_of_a_uniform_map_give_unit_flux_and_no_photocentre(rng) -> None:
    s = np.zeros(bm.n_coeffs(5))
    s[0] = 2.0 * np.sqrt(np.pi)  # R_00 = 1/(2 sqrt(pi)): the uniform unit map
    t = rng.uniform(0, 3, 20)
    np.testing.assert_allclose(bm.observables(s, 0.4, t, kind="photometry",
                                              limb_darkening=(0.5, 0.1)),
                               1.0, atol=1e-13)
    np.testing.assert_allclose(bm.observables(s, 0.4, t), 0.0, atol=1e-13)


BAD_OBSERVABLES = [
    ({"kind": "spectra"}, {}),
    ({"kind": "photometry", "position_angle": 1.0}, {}),
    ({"kind": "photometry", "scan_angle": np.zeros(6)}, {}),
    ({"kind": "celestial", "position_angle": 7.0}, {}),
    ({"kind": "celestial", "scan_angle": np.zeros(6)}, {}),
    ({"kind": "along_scan"}, {}),
    ({"kind": "along_scan", "scan_angle": np.zeros(5)}, {}),
    ({"kind": "along_scan", "scan_angle": np.full(6, 7.0)}, {}),
    ({"limb_darkening": (np.nan,)}, {}),
    ({"limb_darkening": (3.0, 3.0)}, {}),
    ({}, {"beta": 2.0}),
    ({}, {"times": [0.0, np.inf, 1.0, 2.0, 3.0, 4.0]}),
    ({}, {"times": []}),
    ({}, {"period": 0.0}),
    ({}, {"period": -1.0}),
    ({}, {"t0": np.nan}),
]


@pytest.mark.parametrize(("kw", "pos"), BAD_OBSERVABLES)
def test_observables_refuse_what_design_matrix_refuses_with_the_same_message(kw, pos) -> None:
    args = {"beta": 0.3, "times": np.linspace(0, 1, 6), "period": 1.0, "t0": 0.0, **pos}
    kind = kw.get("kind", "astrometry")
    rest = {k: v for k, v in kw.items() if k != "kind"}
    with pytest.raises(ValueError) as want:
        bm.design_matrix(3, args["beta"], args["times"], args["period"], args["t0"], kind, **rest)
    with pytest.raises(ValueError) as got:
        bm.observables(np.ones(16), args["beta"], args["times"], args["period"], args["t0"],
                       kind=kind, **rest)
    assert str(got.value) == str(want.value)


@pytest.mark.parametrize("coeffs", [np.ones(15), np.ones((2, 16)), np.array([1.0 + 1j] * 4),
                                    ["a"] * 4, [np.nan] * 4])
def test_observables_refuse_bad_coefficients(coeffs) -> None:
    with pytest.raises(ValueError, match="coeff"):
        bm.observables(coeffs, 0.3, np.linspace(0, 1, 6))
