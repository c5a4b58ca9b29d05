"""The evidence's per-evaluation numerics (bayesmap.model.evidence): the fast paths against the
exact one.

At the model's period the evidence forms P = LgᵀR straight from the per-frequency factors
(:class:`WhitenedColumns`) and factors S by Cholesky where its Jacobi-scaled form is
certified well conditioned (:meth:`WhitenedColumns.certified`, else a shifted
factorisation: :func:`cholesky_terms`).  The oracle here is the exact QR form of the dense
R (:func:`qr_terms` on ``frame(prior_factor(...))``), on varied models and parameters: prior
far above and far below the noise, rank-deficient β = 0 and ±π/2, sky frames with
nuisances, limb darkening; and the complex path of the whitened columns
(tests/_oracles.py).  The dense-Gaussian and mpmath oracles of the whole evidence are in
test_linear.py.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.forward.design import rotated_kernels
from bayesmap.model import evidence as ev
from tests._oracles import complex_whitened_columns


def _joint(rng, L, n, sigma):
    t = np.sort(rng.uniform(0, 4, n))
    a = bm.spot(L, 0.25, 0.5, 0.2)
    x, y = np.split(bm.design_matrix(L, 0.7, t) @ a, 2)
    f = bm.design_matrix(L, 0.7, t, kind="photometry") @ a
    ast = bm.AstrometricData(t, x + sigma * rng.normal(size=n), y + sigma * rng.normal(size=n),
                             sigma)
    pho = bm.PhotometricData(t, f + sigma * rng.normal(size=n), sigma)
    return ast, pho


def _models(rng):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.AliasingWarning)
        ast, pho = _joint(rng, 6, 40, 1e-3)
        yield bm.SurfaceModel(6, astrometry=ast, photometry=pho)
        yield bm.SurfaceModel(6, astrometry=ast, photometry=pho, limb_darkening="quadratic")
        ast2, pho2 = _joint(rng, 4, 7, 1e-2)  # fewer epochs than 2L+1: G rank-deficient
        yield bm.SurfaceModel(4, astrometry=ast2, photometry=pho2)
        t = np.sort(rng.uniform(0, 5, 50))
        psi = rng.uniform(0, 2 * np.pi, t.size)
        w = 0.05 * rng.normal(size=t.size)
        scan = bm.AlongScanData(t, w, 0.02, psi, parallax_factor=rng.uniform(-1, 1, t.size))
        yield bm.SurfaceModel(
            5, along_scan=scan,
            photometry=bm.PhotometricData(t, 1 + 1e-3 * rng.normal(size=t.size), 1e-3),
            angular_radius=0.3)


def _params(rng, model, K=24):
    b = rng.uniform(-np.pi / 2 if model.sky else 0.0, np.pi / 2, K)
    b[:4] = [0.0, np.pi / 2, -np.pi / 2 if model.sky else 1e-9, 1e-7]
    lam = 10 ** rng.uniform(-7, 9, K)
    lam[:4] = [1e-6, 1e-6, 1e-6, 1e-6]
    kw = {"beta": b, "lam": lam, "gamma": rng.uniform(0.5, 3, K), "kappa": rng.uniform(0.5, 6, K)}
    if model.sky:
        kw["position_angle"] = rng.uniform(0, 2 * np.pi, K)
        kw["angular_radius"] = rng.uniform(0.1, 1.0, K)
    if model.n_limb:
        kw["u1"], kw["u2"] = rng.uniform(0, 0.5, K), rng.uniform(0, 0.3, K)
    return kw


def _exact(model, kw):
    """(quad, logdet) by the exact QR form of the dense R, as before the fast path."""
    K = kw["beta"].size
    u = (np.stack([kw[f"u{k + 1}"] for k in range(model.n_limb)], axis=-1) if model.n_limb
         else np.zeros((K, 0)))
    eng = model.engine
    var = model.prior.degree_variance(model.L, kw)
    c = rotated_kernels(model.L, kw["beta"], eng.kernels, limb_darkening=u)
    R = ev.frame(ev.prior_factor(*ev.frequency_factors(c, var, eng.pad, eng.wf), eng.layout,
                                 eng.r_map, model.L),
                 kw.get("position_angle") if model.sky else None, _scales(model, kw, K), model.L,
                 model.nuisances.sd)
    pr = eng.data
    return ev.qr_terms(R, pr.Lg, pr.v, pr.chi2_0, eng.logdet_D)


def _scales(model, kw, K):
    return [(i, kw.get("angular_radius", np.ones(K))) for i, _ in model.engine.scaled]


def test_log_evidence_matches_the_exact_qr_form_on_varied_models(rng) -> None:
    for model in _models(rng):
        kw = _params(rng, model)
        quad, logdet = _exact(model, kw)
        want = -0.5 * (quad + logdet + model.n_data * np.log(2 * np.pi))
        got = model.log_evidence(**kw)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-9)


def test_whitened_columns_are_lg_transpose_r_with_its_columns_permuted(rng) -> None:
    for model in _models(rng):
        kw = _params(rng, model, K=6)
        K, L = 6, model.L
        u = np.zeros((K, 0)) if not model.n_limb else np.stack([kw["u1"], kw["u2"]], axis=-1)
        eng = model.engine
        var = model.prior.degree_variance(L, kw)
        us0, us = ev.frequency_factors(
            rotated_kernels(L, kw["beta"], eng.kernels, limb_darkening=u), var, eng.pad, eng.wf)
        om = kw.get("position_angle") if model.sky else None
        R = ev.frame(ev.prior_factor(us0, us, eng.layout, eng.r_map, L), om, _scales(model, kw, K),
                     L, model.nuisances.sd)
        T = ev.channel_turn(om, _scales(model, kw, K), us0.shape[1])
        PT = complex_whitened_columns(eng.columns, us0, us, T)
        k = us0.shape[2]
        perm = list(range(k))
        # PT: per f the A then the B columns; R: all A columns, then all B columns
        for f in range(L):
            perm += [k + f * k + j for j in range(k)] + [k + L * k + f * k + j for j in range(k)]
        perm += list(range(k + 2 * L * k, R.shape[2]))
        want = np.swapaxes(eng.data.Lg.T @ R, 1, 2)[:, perm]
        kept = np.arange(want.shape[1]) if eng.columns.rows is None else eng.columns.rows
        np.testing.assert_allclose(PT, want[:, kept], rtol=0, atol=1e-12 * np.max(np.abs(want)))
        dropped = np.setdiff1d(np.arange(want.shape[1]), kept)  # the factor's structural zeros
        assert (dropped.size == (0 if L < 2 else 2 * 3)
                and np.max(np.abs(want[:, dropped]), initial=0.0) < 1e-14 * np.max(np.abs(want)))


def test_channel_turn_is_the_identity_without_sky_or_scale() -> None:
    assert ev.channel_turn(None, [(0, np.ones(3)), (1, np.ones(3))], 3) is None
    assert ev.channel_turn(None, [], 3) is None
    T = ev.channel_turn(np.array([0.3]), [(0, np.array([2.0])), (1, np.array([2.0]))], 3)[0]
    np.testing.assert_allclose(T, [[2 * np.cos(0.3), -2 * np.sin(0.3), 0],
                                   [2 * np.sin(0.3), 2 * np.cos(0.3), 0],
                                   [0, 0, 1]])


def test_cholesky_terms_agree_with_qr_where_certified_and_refuse_near_collinear_columns(
    rng,
) -> None:
    q, r, K = 30, 20, 8
    # column norms spread by 1e8
    PT = rng.normal(size=(K, r, q)) * 10 ** rng.uniform(-3, 5, (K, r, 1))
    v = rng.normal(size=q) * 30
    PT[-1, 1] = PT[-1, 0] * (1 + 1e-9)  # two huge, nearly parallel columns: S̃ nearly singular
    PT[-1, 0] *= 1e6
    PT[-1, 1] *= 1e6
    quad, logdet, ok = ev.cholesky_terms(PT, v, 1.5, 2.5)
    assert ok[:-1].all() and not ok[-1]
    qq, lq = ev.qr_whitened(np.swapaxes(PT, 1, 2), v, 1.5, 2.5)
    np.testing.assert_allclose(quad[:-1], qq[:-1], rtol=1e-12)
    np.testing.assert_allclose(logdet[:-1], lq[:-1], rtol=1e-12)
    assert np.isnan(quad[-1]) and np.isnan(logdet[-1])


@pytest.mark.parametrize("cplx", [False, True])
def test_pivoted_row_factor_reproduces_the_gram_and_keeps_zero_rows_zero(rng, cplx) -> None:
    F = rng.normal(size=(5, 4, 3, 7)) + (1j * rng.normal(size=(5, 4, 3, 7)) if cplx else 0)
    F[:, :, 1] = 0.0
    F[0, 0, 2] = 1e-3 * F[0, 0, 0]  # a dependent row leaves only a rounding-level residual column
    P = ev.pivoted_row_factor(F)
    np.testing.assert_allclose(P @ np.conj(np.swapaxes(P, -1, -2)),
                               F @ np.conj(np.swapaxes(F, -1, -2)), atol=1e-12)
    assert np.all(P[:, :, 1] == 0)
    assert np.max(np.abs(P[0, 0, :, 2])) < 1e-13


def test_a_parameter_set_gives_the_same_bits_alone_or_in_a_batch(rng) -> None:
    for model in _models(rng):
        kw = _params(rng, model, K=12)
        batch = model.log_evidence(**kw)
        rows = [model.log_evidence(**{k: v[i:i + 1] for k, v in kw.items()})[0] for i in range(12)]
        np.testing.assert_array_equal(batch, rows)


def _scaled_lambda_min(PT):
    S = PT @ np.swapaxes(PT, 1, 2)
    S[:, np.arange(S.shape[1]), np.arange(S.shape[1])] += 1.0
    sc = 1.0 / np.sqrt(np.einsum("kii->ki", S))
    return np.linalg.eigvalsh(S * sc[:, :, None] * sc[:, None, :])[:, 0]


def test_block_certificate_accepts_well_conditioned_sets_and_refuses_an_ill_conditioned_one(
    rng,
) -> None:
    """WhitenedColumns.certified proves λmin(S̃) > 1/SCALED_CONDITION_MAX from the factors alone.

    Random factors with column scales spread over 1e12 (so that Δ² spans 1e24; most of them
    give an ill-conditioned S̃), with and without a turn by Ω and θ★: whatever it certifies
    must have λmin(S̃) > μ (the proof in its docstring), and it must certify the sets of a
    real prior, far above and far below the noise.  A set whose
    first two frequency-1 columns are nearly parallel (S̃ nearly singular) is refused, and
    cholesky_terms then refuses it too (its shifted factorisation), leaving it to the exact QR.
    """
    model = next(_models(rng))
    W, L, mu = model.engine.columns, model.L, 1.0 / ev.SCALED_CONDITION_MAX
    assert W.g > 1e-3  # 2-D astrometry and photometry at 40 epochs: G has full rank
    K, nh = 64, 3
    u0 = rng.normal(size=(K, nh, nh)) * 10 ** rng.uniform(-6, 6, (K, 1, nh))
    u = rng.normal(size=(K, L, nh, nh)) * 10 ** rng.uniform(-6, 6, (K, L, 1, nh))
    # frequency 1: columns 0 and 1 nearly parallel and large
    u[-1, 0, :, 1] = u[-1, 0, :, 0] * (1 + 1e-9)
    u[-1, 0, :, :2] *= 1e6
    theta = rng.uniform(0.5, 2.0, K)
    for T in (None, ev.channel_turn(rng.uniform(0, 2 * np.pi, K), [(0, theta), (1, theta)], nh)):
        PT = W.columns(u0, u, T)
        D2 = 1.0 + np.einsum("krq,krq->kr", PT, PT)
        ok = W.certified(u0, u, T, D2)
        lmin = _scaled_lambda_min(PT)
        assert np.all(lmin[ok] > mu)  # never certifies a set it should not
        assert not ok[-1] and lmin[-1] < 1e-6
        assert ok.any()
        quad, logdet, good = ev.cholesky_terms(PT, model.engine.data.v, 1.5, 2.5,
                                               lambda d2, T=T: W.certified(u0, u, T, d2))
        assert not good[-1] and np.all(good[lmin > 2 * mu])
        qq, lq = ev.qr_whitened(np.swapaxes(PT, 1, 2), model.engine.data.v, 1.5, 2.5)
        np.testing.assert_allclose(quad[good], qq[good], rtol=1e-10)
        np.testing.assert_allclose(logdet[good], lq[good], rtol=1e-10)
    # a real prior near and far from the data's scale: all certified, and λmin(S̃) > μ there
    kw = _params(rng, model, K=24)
    var = model.prior.degree_variance(L, kw)
    c, _ = bm.forward.kernel_parts(L, kw["beta"], model.engine.ids, np.zeros(0))
    a0, a1 = ev.frequency_factors(c, var, model.engine.pad, model.engine.wf)
    PT = W.columns(a0, a1, None)
    ok = W.certified(a0, a1, None, 1.0 + np.einsum("krq,krq->kr", PT, PT))
    assert ok.all() and np.all(_scaled_lambda_min(PT) > mu)


def test_rank_deficient_data_disable_the_block_certificate(rng) -> None:
    model = list(_models(rng))[2]  # 7 epochs at L = 4: G has rank 21 < 27
    assert model.engine.columns.g == 0.0
    u0, u = np.ones((2, 3, 3)), np.ones((2, model.L, 3, 3))
    assert not model.engine.columns.certified(
        u0, u, None, np.ones((2, model.engine.columns._n))).any()
