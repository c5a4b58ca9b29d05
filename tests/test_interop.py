"""Interop with starry / jaxoplanet.starry: exact round trips, an oracle for the basis map, light
curves.

The oracle for the mapping is the formula of CONVENTIONS.md ("Relation to starry and
jaxoplanet.starry"), I(n) = (2/sqrt(pi)) sum y_lm R_lm(n_y, n_z, n_x), evaluated with
scipy's harmonics (``_oracles.real_basis``), never with bayesmap's.  The light-curve tests
need jaxoplanet and are skipped without it.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from _oracles import hemisphere_rule, real_basis
from scipy.spatial.transform import Rotation

import bayesmap as bm
from bayesmap.sphere.interop import basis_rotation


def _random_directions(rng: np.random.Generator, k: int) -> np.ndarray:
    v = rng.normal(size=(k, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _starry_intensity_oracle(y: np.ndarray, n: np.ndarray) -> np.ndarray:
    """I(n) = (2/sqrt(pi)) sum_lm y_lm R_lm(n'), n' = (n_y, n_z, n_x), straight from
    CONVENTIONS.md."""
    L = round(np.sqrt(y.size)) - 1
    nprime = n[:, [1, 2, 0]]
    colat = np.arccos(np.clip(nprime[:, 2], -1.0, 1.0))
    lon = np.arctan2(nprime[:, 1], nprime[:, 0])
    return 2.0 / np.sqrt(np.pi) * real_basis(L, colat, lon) @ y


# ---------------------------------------------------------------- round trips and the map itself


@pytest.mark.parametrize("L", [0, 1, 2, 5, 12])
def test_round_trips_are_exact(rng: np.random.Generator, L: int) -> None:
    n = (L + 1) ** 2
    for shape in [(n,), (3, n), (2, 4, n)]:
        a = rng.normal(size=shape)
        np.testing.assert_allclose(bm.from_starry(bm.to_starry(a)), a, rtol=0, atol=1e-13)
        np.testing.assert_allclose(bm.to_starry(bm.from_starry(a)), a, rtol=0, atol=1e-13)
        assert bm.to_starry(a).shape == shape and bm.from_starry(a).shape == shape


def test_batches_convert_row_by_row(rng: np.random.Generator) -> None:
    y = rng.normal(size=(2, 3, 25))
    batch = bm.from_starry(y)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(batch[i, j], bm.from_starry(y[i, j]), rtol=0, atol=1e-15)


@pytest.mark.parametrize("L", [0, 1, 3, 6])
def test_from_starry_reproduces_the_conventions_intensity(rng: np.random.Generator, L: int) -> None:
    """bm.evaluate(from_starry(y)) at body directions equals the CONVENTIONS.md formula (scipy
    oracle)."""
    y = rng.normal(size=(L + 1) ** 2)
    n = _random_directions(rng, 200)
    lat = np.arcsin(np.clip(n[:, 2], -1.0, 1.0))
    lon = np.arctan2(n[:, 1], n[:, 0])
    np.testing.assert_allclose(bm.evaluate(bm.from_starry(y), lat, lon),
                               _starry_intensity_oracle(y, n),
                               rtol=0, atol=1e-12 * max(1.0, np.abs(y).sum()))


def test_blocks_are_orthogonal_and_the_cyclic_axis_permutation_has_order_three() -> None:
    # n -> (n_y, n_z, n_x) applied three times is the identity, so (M^l)^3 = 1 for every l.
    for l in range(9):
        M = basis_rotation(l)
        np.testing.assert_allclose(M @ M.T, np.eye(2 * l + 1), rtol=0, atol=1e-13)
        np.testing.assert_allclose(M @ M @ M, np.eye(2 * l + 1), rtol=0, atol=1e-13)
        assert not M.flags.writeable
    # l = 1: R_{1,-1}, R_{1,0}, R_{1,1} are proportional to y, z, x, so (y', z', x') = (z, x, y)
    np.testing.assert_allclose(basis_rotation(1), [[0, 1, 0], [0, 0, 1], [1, 0, 0]],
                               rtol=0, atol=1e-15)
    # l = 2 also moves the m = 0 harmonic: Y_20(n') ~ 3 n_x^2 - 1 mixes into m = 0 and m = 2.
    assert (abs(basis_rotation(2)[2, 2] + 0.5) < 1e-15
            and abs(basis_rotation(2)[2, 4] - np.sqrt(3) / 2) < 1e-15)


def test_uniform_map_normalisation() -> None:
    # starry's y_00 = 1 has intensity 1/pi and unit starry flux (= pi F).
    a = bm.from_starry([1.0])
    np.testing.assert_allclose(bm.evaluate(a, 0.3, 1.0), 1.0 / np.pi, rtol=1e-15)
    F = bm.design_matrix(0, 0.4, np.linspace(0, 1, 5), kind="photometry") @ a
    np.testing.assert_allclose(np.pi * F, 1.0, rtol=1e-14)
    # bayesmap's I = 1 is a_00 = 2 sqrt(pi), i.e. y_00 = pi
    np.testing.assert_allclose(bm.to_starry([2.0 * np.sqrt(np.pi)]), [np.pi], rtol=1e-15)


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("func", [bm.to_starry, bm.from_starry])
def test_bad_input_is_refused_with_what_was_expected(func) -> None:
    with pytest.raises(ValueError, match=r"expected .*\(L\+1\)\*\*2.*got shape \(5,\)"):
        func(np.zeros(5))
    with pytest.raises(ValueError, match=r"\(L\+1\)\*\*2.*got shape \(2, 8\)"):
        func(np.zeros((2, 8)))
    with pytest.raises(ValueError, match=r"got shape \(0,\)"):
        func([])
    with pytest.raises(ValueError, match="got a scalar"):
        func(1.0)
    with pytest.raises(ValueError, match="expected finite values.*1 non-finite"):
        func([1.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="expected finite values"):
        func([[1.0, 0.0, np.inf, 0.0]])
    with pytest.raises(ValueError, match="to be real.*complex"):
        func(np.array([1.0, 0.0, 0.0, 0.0], dtype=complex))
    with pytest.raises(ValueError, match="numeric"):
        func(["a", "b", "c", "d"])
    with pytest.raises(ValueError, match="numeric"):
        func([object(), 1.0, 2.0, 3.0])


def test_basis_rotation_refuses_a_bad_degree() -> None:
    with pytest.raises(ValueError, match="non-negative integer"):
        basis_rotation(-1)
    with pytest.raises(ValueError, match="non-negative integer"):
        basis_rotation(1.5)


# ---------------------------------------------------------------- light curves against jaxoplanet


@pytest.fixture(scope="module")
def jaxoplanet_starry():
    pytest.importorskip("jaxoplanet")
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxoplanet.starry import Surface, Ylm
    from jaxoplanet.starry.light_curves import surface_light_curve

    # u: array of static length, so one compilation per K
    @jax.jit
    def _flux(y, inc, phase, times, period, u):
        # Ylm.from_dense divides by y_00 unless told not to; Surface then keeps y_00 as the
        # amplitude.
        surface = Surface(y=Ylm.from_dense(y, normalize=False), inc=inc, u=tuple(u), period=period,
                          phase=phase)
        theta = surface.rotational_phase(times)  # 2 pi t / P + phase
        return jax.vmap(lambda th: surface_light_curve(surface, theta=th))(theta)

    def light_curve(y: np.ndarray, beta: float, times: np.ndarray, period: float, t0: float,
                    u: tuple[float, ...] = ()) -> np.ndarray:
        """jaxoplanet's flux of starry map y at inc = pi/2 - beta, phase theta = omega (t - t0)."""
        return np.asarray(_flux(y, np.pi / 2 - beta, -2.0 * np.pi * t0 / period, times, period,
                                 np.asarray(u, dtype=float)))

    return light_curve


def _random_starry_map(rng: np.random.Generator, L: int) -> np.ndarray:
    y = 0.3 * rng.normal(size=(L + 1) ** 2) / (
        1.0 + np.repeat(np.arange(L + 1), 2 * np.arange(L + 1) + 1))
    y[0] = 1.7  # not 1, so the overall scale is tested too
    return y


BETAS = [0.0, 0.35, -0.6, 1.1, -1.45]


@pytest.mark.parametrize("L", [4, 6])
def test_light_curve_matches_jaxoplanet(rng: np.random.Generator, jaxoplanet_starry,
                                        L: int) -> None:
    y = _random_starry_map(rng, L)
    period, t0 = 1.7, 0.3
    times = np.sort(rng.uniform(-2.0, 4.0, 80))
    for beta in BETAS:
        reference = jaxoplanet_starry(y, beta, times, period, t0)
        A = bm.design_matrix(L, beta, times, period, t0, kind="photometry")
        flux = np.pi * A @ bm.from_starry(y)
        assert np.ptp(reference) > 1e-3  # a light curve with something in it, not a constant
        np.testing.assert_allclose(flux, reference, rtol=0, atol=1e-11)


def _oracle_flux(a: np.ndarray, beta: float, times: np.ndarray, period: float, t0: float,
                 u: tuple[float, ...]) -> np.ndarray:
    """F(t) = (1/pi) sum_v w I(R(t)^-1 v) l(mu) mu by exact quadrature, with CONVENTIONS.md's
    law l(mu)."""
    L = round(np.sqrt(a.size)) - 1
    v, wt = hemisphere_rule(L + len(u))
    mu = v[:, 0]
    norm = 1.0 - sum(2.0 * uk / ((k + 1) * (k + 2)) for k, uk in enumerate(u, start=1))
    ld = (1.0 - sum(uk * (1.0 - mu) ** k for k, uk in enumerate(u, start=1))) / norm
    out = []
    for t in times:
        R = (Rotation.from_rotvec([0.0, beta, 0.0])
             * Rotation.from_rotvec([0.0, 0.0, 2 * np.pi * (t - t0) / period]))
        n = R.apply(v, inverse=True)
        Yb = real_basis(L, np.arccos(np.clip(n[:, 2], -1.0, 1.0)), np.arctan2(n[:, 1], n[:, 0]))
        out.append((wt * mu * ld) @ Yb @ a / np.pi)
    return np.array(out)


def test_jaxoplanet_limb_darkened_flux_is_pi_times_the_conventions_flux(rng: np.random.Generator,
                                                                         jaxoplanet_starry) -> None:
    """Fixes what the limb-darkened comparison below expects: jaxoplanet's flux = pi F with N(u)
    normalisation."""
    L, period, t0 = 4, 1.3, -0.2
    y = _random_starry_map(rng, L)
    times = np.sort(rng.uniform(0.0, 3.0, 25))
    for beta, u in [(0.2, (0.4, 0.25)), (-0.9, (0.7, -0.1)), (1.3, (0.55, 0.0))]:
        reference = jaxoplanet_starry(y, beta, times, period, t0, u=u)
        flux = np.pi * _oracle_flux(bm.from_starry(y), beta, times, period, t0, u)
        np.testing.assert_allclose(flux, reference, rtol=0, atol=1e-11)
        # and it differs from the light curve without limb darkening, so the check has teeth
        assert np.max(np.abs(reference - jaxoplanet_starry(y, beta, times, period, t0))) > 1e-3


def test_limb_darkened_light_curve_matches_jaxoplanet(rng: np.random.Generator,
                                                      jaxoplanet_starry) -> None:
    if "limb_darkening" not in inspect.signature(bm.design_matrix).parameters:
        pytest.skip("bm.design_matrix has no limb_darkening argument in this version")
    L, period, t0 = 5, 2.1, 0.4
    y = _random_starry_map(rng, L)
    times = np.sort(rng.uniform(-1.0, 5.0, 60))
    for beta in BETAS:
        for u in [(0.4, 0.25), (0.8, -0.2), (0.0, 0.0)]:
            reference = jaxoplanet_starry(y, beta, times, period, t0, u=u)
            A = bm.design_matrix(L, beta, times, period, t0, kind="photometry", limb_darkening=u)
            np.testing.assert_allclose(np.pi * A @ bm.from_starry(y), reference, rtol=0, atol=1e-10)
