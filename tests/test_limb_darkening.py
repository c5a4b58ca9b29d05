"""Limb darkening: kernels against sympy, design matrices against a brute-force hemisphere
integral that carries l(mu), the normalisation, and the new selection rules.

Oracles: exact sympy integrals (the phi-integral of cos^p phi e^{i m phi} and the u-integral
of (1-u^2)^{p/2} Pbar_l^m), and ``_oracles.oracle_design`` with the profile of CONVENTIONS.md.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
import sympy as sp
from _oracles import limb_profile, oracle_design
from test_kernels import lm_list, pbar, phi, s, u, u_integral

import bayesmap as bm
from bayesmap.sphere import kernels as kmod

LAWS = ((0.6,), (0.4, 0.25), (0.9, -0.2))
BETAS = (0.0, 0.4, -0.9, np.pi / 2)
TIMES = np.sort(np.random.default_rng(11).uniform(-2.0, 5.0, 11))
PERIOD, T0 = 1.3, 0.2


@cache
def sympy_power_kernels(L: int, p: int) -> dict[str, np.ndarray]:
    out: dict[str, list[complex]] = {"x": [], "y": [], "flux": []}
    for l, m in lm_list(L):
        P = pbar(l, m)
        ic = sp.integrate(sp.cos(phi) ** p * sp.exp(sp.I * m * phi), (phi, -sp.pi / 2, sp.pi / 2))
        isc = sp.integrate(sp.sin(phi) * sp.cos(phi) ** p * sp.exp(sp.I * m * phi),
                           (phi, -sp.pi / 2, sp.pi / 2))
        vals = {"flux": u_integral(s**p * P) * ic, "x": u_integral(s ** (p + 1) * P) * isc,
                "y": u_integral(u * s**p * P) * ic}
        for ch, val in vals.items():
            out[ch].append(complex(sp.N(val / sp.pi, 30)))
    return {c: np.array(v) for c, v in out.items()}


@pytest.mark.parametrize("p", [2, 3])
@pytest.mark.parametrize("ch", ["x", "y", "flux"])
def test_power_kernels_match_sympy(p, ch):
    ref = sympy_power_kernels(5, p)[ch]
    got = kmod.power_kernel(5, ch, p)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)
    assert np.all((ref == 0) == (got == 0)), (
        "a kernel the exact integral makes zero must be stored as 0")


@pytest.mark.parametrize("p", [1, 2, 3, 4])
def test_phi_integrals_of_powers_match_sympy(p):
    for m in range(-6, 7):
        ic = sp.integrate(sp.cos(phi) ** p * sp.exp(sp.I * m * phi), (phi, -sp.pi / 2, sp.pi / 2))
        isc = sp.integrate(sp.sin(phi) * sp.cos(phi) ** p * sp.exp(sp.I * m * phi),
                           (phi, -sp.pi / 2, sp.pi / 2))
        assert abs(kmod.phi_integral_cos(m, p) - complex(sp.N(ic, 30))) < 1e-15
        assert abs(kmod.phi_integral_sincos(m, p) - complex(sp.N(isc, 30))) < 1e-15


@pytest.mark.parametrize("p", [2, 3, 4])
def test_degree_rule_is_exact_orthogonality(p):
    """Where the derived rule stores zero, the exact integral is zero; where it keeps a degree, some
    order of it is non-zero (so the rule is neither too strict nor too loose)."""
    L = 7
    for ch in ("x", "y", "flux"):
        k = kmod.power_kernel(L, ch, p)
        l = np.array([lm[0] for lm in lm_list(L)])
        u_int = dict(zip(("flux", "x", "y"), kmod.u_integrals(L, p)))[ch]
        seen = kmod.degrees_seen(np.arange(L + 1), p, ch)
        for deg in range(L + 1):
            if seen[deg]:
                assert np.any(k[l == deg] != 0) or deg == 0, (ch, p, deg)
            else:  # the raw quadrature (before the rule) is zero to rounding
                lo, hi = deg * (deg + 1) // 2, (deg + 1) * (deg + 2) // 2
                assert np.max(np.abs(u_int[lo:hi])) < 1e-14 or np.all(k[l == deg] == 0)
                assert np.all(k[l == deg] == 0)


def test_raw_quadrature_vanishes_where_the_rule_says_zero():
    """The u-integral computed without any rule is ~0 for the degrees the rule removes, at orders
    whose phi-integral is non-zero (so the zero is the u-integral's, the orthogonality)."""
    L = 9
    for p in (1, 2, 3):
        IF, IX, IY = kmod.u_integrals(L, p)
        for ch, I in (("flux", IF), ("x", IX), ("y", IY)):
            for deg in range(L + 1):
                if kmod.degrees_seen(np.array([deg]), p, ch)[0]:
                    continue
                for m in range(deg + 1):
                    parity_ok = (deg - m) % 2 == (1 if ch == "y" else 0)
                    phi_int = (kmod.phi_integral_sincos(m, p) if ch == "x"
                               else kmod.phi_integral_cos(m, p))
                    if parity_ok and abs(phi_int) > 0:
                        assert abs(I[deg * (deg + 1) // 2 + m]) < 1e-13, (ch, p, deg, m)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("beta", BETAS)
def test_design_matrices_match_brute_force_with_limb_darkening(law, beta):
    L = 5
    ref = oracle_design(L, beta, TIMES, PERIOD, T0, limb_darkening=law)
    for kind, chans in (("astrometry", ("x", "y")), ("photometry", ("flux",)), ("x", ("x",)),
                        ("flux", ("flux",))):
        got = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind, limb_darkening=law)
        want = np.concatenate([ref[c] for c in chans])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.max(np.abs(want)))


@pytest.mark.parametrize("law", LAWS)
def test_sky_kinds_carry_limb_darkening(law):
    L, beta, om = 4, 0.5, 2.1
    psi = np.random.default_rng(3).uniform(-np.pi, np.pi, TIMES.size)
    ref = oracle_design(L, beta, TIMES, PERIOD, T0, limb_darkening=law)
    X, Y = ref["x"], ref["y"]
    cel = bm.design_matrix(L, beta, TIMES, PERIOD, T0, "celestial", position_angle=om,
                           limb_darkening=law)
    np.testing.assert_allclose(cel, np.concatenate([-np.cos(om) * X + np.sin(om) * Y,
                                                    np.sin(om) * X + np.cos(om) * Y]), atol=1e-12)
    al = bm.design_matrix(L, beta, TIMES, PERIOD, T0, "along_scan", position_angle=om,
                          scan_angle=psi, limb_darkening=law)
    np.testing.assert_allclose(al, np.sin(om - psi)[:, None] * X + np.cos(om - psi)[:, None] * Y,
                               atol=1e-12)


def test_uniform_map_has_unit_flux_at_every_law():
    rng = np.random.default_rng(0)
    c = np.zeros(bm.n_coeffs(6))
    c[0] = np.sqrt(4 * np.pi)
    for _ in range(20):
        law = tuple(rng.uniform(-0.5, 1.0, rng.integers(1, 4)))
        if kmod.normalisation(np.array(law)) <= 0:
            continue
        beta = rng.uniform(-np.pi / 2, np.pi / 2)
        F = bm.design_matrix(6, beta, TIMES, kind="photometry", limb_darkening=law) @ c
        XY = bm.design_matrix(6, beta, TIMES, kind="astrometry", limb_darkening=law) @ c
        np.testing.assert_allclose(F, 1.0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(XY, 0.0, atol=1e-14)


def test_profile_normalisation_by_quadrature():
    """N(u) makes (1/pi) int l(mu) mu dOmega = 2 int_0^1 l(mu) mu dmu = 1."""
    x, w = np.polynomial.legendre.leggauss(10)
    mu, w = 0.5 * (x + 1), 0.5 * w
    for law in LAWS + ((0.1, 0.2, 0.3),):
        assert abs(2 * np.sum(w * limb_profile(mu, law) * mu) - 1.0) < 1e-14


def test_limb_darkened_sensitivity_is_affine_in_u_up_to_normalisation():
    """B(beta, u) N(u) = B_0 + sum_k u_k B_k: the pieces the evidence precomputes."""
    L, beta = 6, 0.7
    B = {law: bm.forward.sensitivity(L, beta, limb_darkening=law)
         * kmod.normalisation(np.array(law))
         for law in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.3, 0.45))}
    pieces = B[(0.3, 0.45)] - (B[(0.0, 0.0)] + 0.3 * (B[(1.0, 0.0)] - B[(0.0, 0.0)])
                               + 0.45 * (B[(0.0, 1.0)] - B[(0.0, 0.0)]))
    assert np.max(np.abs(pieces)) < 1e-14
    np.testing.assert_allclose(B[(0.0, 0.0)], bm.forward.sensitivity(L, beta), atol=1e-15)


def test_selection_rules_change_with_limb_darkening():
    """Photometry sees odd l >= 3 and astrometry even l >= 4 exactly when u1 + 2 u2 != 0."""
    L, beta = 6, 0.6
    l = np.repeat(np.arange(L + 1), 2 * np.arange(L + 1) + 1)
    t = np.arange(4 * L + 4) / (4 * L + 4)

    def seen(kind, law):
        A = bm.design_matrix(L, beta, t, kind=kind, limb_darkening=law)
        return {int(d) for d in np.unique(l[np.max(np.abs(A), axis=0) > 1e-12])}

    assert seen("photometry", ()) == {0, 1, 2, 4, 6}
    assert seen("astrometry", ()) == {1, 2, 3, 5}
    assert seen("photometry", (0.5, 0.1)) == set(range(L + 1))
    assert seen("astrometry", (0.5, 0.1)) == set(range(1, L + 1))
    # u1 + 2 u2 = 0: the mu^2 term vanishes, the mu^3 term only reaches l <= 4 (astrometry) and
    # l <= 3
    assert seen("photometry", (0.4, -0.2)) == {0, 1, 2, 3, 4, 6}
    assert seen("astrometry", (0.4, -0.2)) == {1, 2, 3, 4, 5}


@pytest.mark.parametrize("bad, match", [((np.nan,), "finite"), ((0.2, np.inf), "finite"),
                                        ((3.0,), "N\\(u\\)"),
                                        (("a",), "numeric"), ((1j,), "complex")])
def test_bad_limb_darkening_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        bm.design_matrix(3, 0.2, TIMES, kind="photometry", limb_darkening=bad)


def test_limb_darkening_per_beta_batch_equals_separate_calls():
    betas = np.array([0.1, -0.5, 1.2])
    laws = np.array([[0.1, 0.2], [0.5, 0.0], [0.3, -0.1]])
    got = bm.forward.rotated_kernels(5, betas, limb_darkening=laws)
    for i in range(3):
        np.testing.assert_allclose(got[i],
                                   bm.forward.rotated_kernels(5, betas[i], limb_darkening=laws[i]),
                                   atol=1e-15)
    with pytest.raises(ValueError, match="shape"):
        bm.forward.rotated_kernels(5, betas, limb_darkening=laws[:2])


# ------------------------------------------------------------------ ranks with limb darkening
REGIMES = (("equator", 0.0), ("interior", 0.7), ("interior", -1.1), ("pole", np.pi / 2))


@pytest.mark.parametrize("law", [(0.5, 0.2), (0.6,), (0.4, -0.2), (0.3, 0.1, 0.2)])
def test_rank_by_counting_matches_numerical_rank_with_limb_darkening(law):
    for L in range(1, 10):
        for regime, beta in REGIMES:
            for kind in ("astrometry", "photometry", "joint"):
                assert bm.rank(L, beta, kind=kind, limb_darkening=law) == \
                    bm.rank_by_counting(L, regime, kind, limb_darkening=law), (law, L, regime, kind)


def test_limb_darkened_rank_formula():
    for L in range(2, 12):
        for regime, beta in REGIMES:
            for kind in ("astrometry", "photometry", "joint"):
                want = bm.rank(L, beta, kind=kind, limb_darkening=(0.45, 0.2))
                assert bm.rank_formula(L, regime, kind, limb_darkening=(0.45, 0.2)) == want, (
                    L, regime, kind)
    for L in range(2, 13):  # the linear law: the same, except the joint rank at the equator
        for regime, beta in REGIMES:
            for kind in ("astrometry", "photometry", "joint"):
                want = bm.rank(L, beta, kind=kind, limb_darkening=(0.6,))
                assert bm.rank_formula(L, regime, kind, limb_darkening=(0.6,)) == want, (
                    L, regime, kind)
    assert bm.rank_formula(10, "interior", "astrometry", limb_darkening=(0.6,)) == 39
    with pytest.raises(ValueError, match="rank_by_counting"):
        bm.rank_formula(10, "interior", "joint", limb_darkening=(0.4, -0.2))
