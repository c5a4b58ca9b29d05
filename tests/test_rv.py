"""Radial velocities: the RV kernels against a brute-force disc integral, the joint evidence
against the dense Gaussian, planets on RV, the exact (divided) form, the FF' limit of Aigrain,
Pont & Zucker (2012), files, and the errors of bad input.

The oracles are written from CONVENTIONS.md ("Radial velocities"): v_los = -(w x r)_x v_eq with
the spin axis w = R_y(beta) z in the sky frame, positive receding (tests/_oracles.py).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _oracles import oracle_rv
from scipy import stats

import bayesmap as bm

P_ROT = 1.7


def _rand_map(rng: np.random.Generator, L: int) -> np.ndarray:
    degree = np.repeat(np.arange(L + 1), 2 * np.arange(L + 1) + 1)
    a = rng.normal(size=(L + 1) ** 2) / (1.0 + degree)
    a[0] = 3.5
    return a


@pytest.mark.parametrize("L, beta, law", [(3, 0.0, ()), (5, 0.45, ()), (6, -0.8, (0.6,)),
                                          (4, 1.3, (0.4, 0.25)), (7, -1.45, (0.7, -0.1))])
def test_rv_rows_match_the_brute_force_disc_integral(rng, L, beta, law) -> None:
    times = np.sort(rng.uniform(-1.0, 4.0, 30))
    v, dv = 2.7, 180.0
    ref = oracle_rv(L, beta, times, P_ROT, 0.3, v, dv, law)
    A = bm.design_matrix(L, beta, times, P_ROT, 0.3, kind="rv", equatorial_velocity=v,
                         convective_blueshift=dv, limb_darkening=law)
    scale = np.max(np.abs(ref["linear"]))
    assert scale > 1.0  # rows with something in them
    np.testing.assert_allclose(A, ref["linear"], rtol=0, atol=1e-10 * scale)
    # F_mu alone, and the observables without forming A
    Amu = bm.design_matrix(L, beta, times, P_ROT, 0.3, kind="flux_mu", limb_darkening=law)
    ref_mu = oracle_rv(L, beta, times, P_ROT, 0.3, 0.0, -1.0, law)["linear"]
    np.testing.assert_allclose(Amu, ref_mu, rtol=0, atol=1e-12)
    a = _rand_map(rng, L)
    got = bm.observables(a, beta, times, P_ROT, 0.3, kind="rv", equatorial_velocity=v,
                         convective_blueshift=dv, limb_darkening=law)
    np.testing.assert_allclose(got, A @ a, rtol=0, atol=1e-10 * scale * np.abs(a).sum())
    # the exact RV of the map: the brute-force ratio
    exact = (ref["linear"] @ a) / (ref["flux"] @ a)
    F = bm.design_matrix(L, beta, times, P_ROT, 0.3, kind="photometry", limb_darkening=law) @ a
    np.testing.assert_allclose((A @ a) / F, exact, rtol=0, atol=1e-10 * np.max(np.abs(exact)))


def test_the_rv_is_receding_on_the_limb_that_turns_away() -> None:
    """A bright spot on the approaching limb gives a negative RV: the signs of the
    conventions, by hand.  Equator-on, at t0 the sub-observer longitude is 0; a spot at
    longitude +90 deg sits at sky X = +1 and the spin (right-handed about +z) carries it away
    from the observer (RV > 0); at longitude -90 deg toward them."""
    L = 12
    t = np.array([0.0])
    for lon, sign in ((np.pi / 2 - 0.3, 1.0), (-np.pi / 2 + 0.3, -1.0)):
        a = bm.spot(L, 0.2, 0.0, lon, contrast=-1.0)  # a bright spot
        rv = bm.observables(a, 0.0, t, P_ROT, kind="rv", equatorial_velocity=2.0)[0]
        assert np.sign(rv) == sign


def _joint(rng: np.random.Generator, L: int, law: tuple[float, ...]):
    times = np.sort(rng.uniform(0.0, 6.0, 36))
    beta = -0.35
    a = bm.spot(L, 0.3, 0.5, 1.0, contrast=0.5)
    ast, phot, _ = bm.observe(a, beta, times, period=P_ROT, snr=60.0, rng=1, limb_darkening=law)
    A = bm.design_matrix(L, beta, times, P_ROT, kind="rv", equatorial_velocity=3.0,
                         convective_blueshift=150.0, limb_darkening=law)
    inst = np.where(np.arange(times.size) % 3 == 0, "HARPS", "ESPRESSO")
    rv = A @ a + np.where(inst == "HARPS", 40.0, -25.0) + rng.normal(0.0, 1.0, times.size)
    data = bm.RadialVelocityData(times, rv, 1.0, instrument=inst)
    return times, beta, ast, phot, data


def test_joint_rv_astrometry_photometry_evidence_is_the_dense_gaussian(rng) -> None:
    L, law = 4, (0.5, 0.2)
    times, beta, ast, phot, data = _joint(rng, L, law)
    model = bm.SurfaceModel(L, P_ROT, astrometry=ast, photometry=phot, radial_velocity=data,
                            equatorial_velocity=bm.Normal(3.0, 0.5),
                            convective_blueshift=bm.Uniform(0.0, 500.0), limb_darkening=law,
                            nuisance_scale=1.0)
    assert model.nuisances.names == ("rv_offset_HARPS", "rv_offset_ESPRESSO")
    assert {p.name for p in model.parameters} >= {"equatorial_velocity", "convective_blueshift"}
    for b, v, dv in ((beta, 3.0, 150.0), (0.9, 2.1, 0.0), (-1.2, 4.4, 400.0)):
        args = {"beta": b, "lam": 0.7, "gamma": 1.3, "kappa": 1.5, "equatorial_velocity": v,
                "convective_blueshift": dv}
        got = model.log_evidence(**args)
        A = model.design(beta=b, equatorial_velocity=v, convective_blueshift=dv)
        # the RV rows by the public design matrix, for an independent stack
        A_rv = np.concatenate([bm.design_matrix(L, b, c.times, P_ROT, kind="rv",
                                                equatorial_velocity=v, convective_blueshift=dv,
                                                limb_darkening=law)
                               for c in model.channels if c.kind == "rv"])
        np.testing.assert_allclose(A[-times.size:], A_rv, rtol=0, atol=1e-9)
        cols = np.concatenate([A * np.sqrt(bm.prior_variance(L, 0.7, 1.3, 1.5)),
                               model.nuisances.columns * model.nuisances.sd], axis=1)
        ref = _dense_logpdf(model.y, np.concatenate([c.sigma for c in model.channels]), cols)
        assert got == pytest.approx(ref, rel=1e-8, abs=1e-8), (b, v, dv)


def test_the_rv_does_not_turn_with_the_position_angle(rng) -> None:
    L = 4
    times = np.sort(rng.uniform(0.0, 6.0, 30))
    a = bm.spot(L, 0.3, 0.5, 1.0)
    psi = rng.uniform(-np.pi, np.pi, times.size)
    w = bm.observe_along_scan(a, 0.4, times, psi, sigma=1e-3, period=P_ROT, position_angle=1.0)
    rv = bm.observe_rv(a, 0.4, times, equatorial_velocity=2.0, sigma=0.5, period=P_ROT)
    model = bm.SurfaceModel(L, P_ROT, along_scan=w, radial_velocity=rv, equatorial_velocity=2.0)
    A1 = model.design(beta=0.4, position_angle=0.3)
    A2 = model.design(beta=0.4, position_angle=2.9)
    n = times.size
    np.testing.assert_array_equal(A1[n:], A2[n:])
    assert np.max(np.abs(A1[:n] - A2[:n])) > 1e-3  # the astrometry does turn


def test_a_planet_on_rv_is_marginalised_exactly_and_recovered(rng) -> None:
    L = 4
    times = np.sort(rng.uniform(0.0, 80.0, 90))
    a = bm.spot(L, 0.25, 0.6, 1.0, contrast=0.6)
    orbit = {"orbital_period": 11.3, "eccentricity": 0.3, "mean_anomaly": 1.0,
             "semi_amplitude": 8.0, "periastron": 0.7}
    data = bm.observe_rv(a, 0.5, times, equatorial_velocity=2.0, sigma=1.0, period=3.0,
                         orbits=[orbit], rng=2, offset=-30.0)
    comp = bm.KeplerOrbit(1, (5.0, 30.0), astrometry=False, radial_velocity=True,
                          semi_amplitude_sd=20.0)
    model = bm.SurfaceModel(L, 3.0, radial_velocity=data, equatorial_velocity=2.0,
                            components=[comp], nuisance_scale=1.0)
    args = {"beta": 0.5, "lam": 1.0, "gamma": 1.0, "kappa": 1.0, "orbital_period": 11.3,
            "eccentricity": 0.3, "mean_anomaly": 1.0}
    # the columns by hand: K cos w (cos nu + e) - K sin w sin nu
    M = 1.0 + 2 * np.pi * times / 11.3
    E = np.array([_kepler(m, 0.3) for m in M])
    nu = 2 * np.arctan2(np.sqrt(1.3) * np.sin(E / 2), np.sqrt(0.7) * np.cos(E / 2))
    C = np.column_stack([np.cos(nu) + 0.3, -np.sin(nu)]) * 20.0
    A = model.design(beta=0.5)
    N = model.nuisances.columns * model.nuisances.sd
    cov = np.diag(data.sigma**2) + A @ np.diag(bm.prior_variance(L, 1.0, 1.0, 1.0)) @ A.T \
        + N @ N.T + C @ C.T
    ref = float(stats.multivariate_normal(np.zeros(times.size), cov).logpdf(model.y))
    assert model.log_evidence(**args) == pytest.approx(ref, rel=1e-9)
    post = model.nuisance_posterior(**args)
    k = [post.names.index("rv_k_cos"), post.names.index("rv_k_sin")]
    truth = 8.0 * np.array([np.cos(0.7), np.sin(0.7)])
    sd = np.sqrt(np.diag(post.cov))[k]
    assert np.all(np.abs(post.mean[k] - truth) < 4 * sd)
    assert np.all(sd < 0.5)
    # the wrong period is far less probable
    assert model.log_evidence(**{**args, "orbital_period": 9.0}) < model.log_evidence(**args) - 50


def _dense_logpdf(y: np.ndarray, sigma: np.ndarray, cols: np.ndarray) -> float:
    """log N(y; 0, D + cols colsᵀ) formed densely in whitened units (C/σσᵀ = I + ...: its
    eigenvalues are at least 1, so the determinant and the solve stay exact whatever the
    channels' scales)."""
    Cw = np.eye(y.size) + (cols / sigma[:, None]) @ (cols / sigma[:, None]).T
    yw = y / sigma
    Lc = np.linalg.cholesky(Cw)
    z = np.linalg.solve(Lc, yw)
    return float(-0.5 * (z @ z) - np.sum(np.log(np.diag(Lc))) - np.sum(np.log(sigma))
                 - 0.5 * y.size * np.log(2 * np.pi))


def _kepler(M: float, e: float) -> float:
    lo, hi = M - 1.0, M + 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid - e * np.sin(mid) < M:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_the_exact_rv_is_the_linear_form_divided_by_the_flux(rng) -> None:
    """divide_by_flux with the true F makes the model's RV rows give the exact RV, as the
    photocentre's do, and relinearize moves toward it from the linear model."""
    L = 5
    times = np.sort(rng.uniform(0.0, 8.0, 60))
    a = bm.spot(L, 0.35, 0.4, 1.0, contrast=0.8)
    exact = bm.observe_rv(a, 0.3, times, equatorial_velocity=3.0, sigma=0.5, period=P_ROT,
                          noise=False)
    phot = bm.PhotometricData(times, bm.design_matrix(L, 0.3, times, P_ROT, kind="photometry")
                              @ a, 1e-4)
    model = bm.SurfaceModel(L, P_ROT, photometry=phot, radial_velocity=exact,
                            equatorial_velocity=3.0)
    F = bm.design_matrix(L, 0.3, times, P_ROT, kind="photometry") @ a
    divided = bm.photocentre.divide_by_flux(model, [None, F])
    A = divided.design(beta=0.3)
    np.testing.assert_allclose(A[times.size:] @ a, exact.rv, rtol=0, atol=1e-9)
    linear = model.design(beta=0.3)[times.size:] @ a
    assert np.max(np.abs(linear - exact.rv)) > 0.02 * np.ptp(exact.rv)  # F = 1 is wrong here
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        relin = bm.relinearize(model, {"beta": 0.3, "lam": 1.0, "gamma": 1.0, "kappa": 1.0},
                               refit=False, iterations=2)
    mean = relin.posterior(beta=0.3, lam=1.0, gamma=1.0, kappa=1.0).mean
    fitted = relin.design(beta=0.3)[times.size:] @ mean
    assert np.max(np.abs(fitted - exact.rv)) < 0.2 * np.max(np.abs(linear - exact.rv))


@pytest.mark.parametrize("radius, law, holds", [(0.05, (), True), (0.1, (), True),
                                                (0.3, (), False), (0.05, (0.6,), False)])
def test_the_ff_prime_relation_is_the_small_spot_limit(radius, law, holds) -> None:
    """Aigrain, Pont & Zucker (2012): RV = -(F'/F0)(1 - F/F0) R*/f for one small dark spot
    without limb darkening, f the flux drop with the spot at disc centre.  Derivation for a
    point spot: dF/dt = f w cos(beta) X and RV = -v_eq cos(beta) X f mu / F, so
    RV = -R* F' (1 - F)/(f F).  It departs for a large spot (mu is not one value over it) and
    with limb darkening (the drop is f l(mu) mu, not f mu)."""
    L, beta, P, v = 30, 0.2, 3.0, 2.0
    t = np.linspace(0.0, P, 600, endpoint=False)
    a = bm.spot(L, radius, 0.3, 0.0, contrast=0.9)
    F = bm.design_matrix(L, beta, t, P, kind="photometry", limb_darkening=law) @ a
    rv = bm.observables(a, beta, t, P, kind="rv", equatorial_velocity=v, limb_darkening=law) / F
    k = np.fft.rfftfreq(t.size, t[1] - t[0]) * 2 * np.pi
    dF = np.fft.irfft(1j * k * np.fft.rfft(F), n=t.size)
    centre = bm.spot(L, radius, beta, 0.0, contrast=0.9)
    f = 1.0 - float(bm.observables(centre, beta, np.zeros(1), P, kind="photometry")[0])
    F0 = np.max(F)
    ffp = -dF / F0 * (1.0 - F / F0) * (1000.0 * v * P / (2 * np.pi)) / f
    err = np.max(np.abs(rv - ffp)) / np.max(np.abs(rv))
    if holds:
        assert err < 0.04
    else:
        assert err > 0.06


def test_rv_files_round_trip_with_instruments(tmp_path) -> None:
    d = bm.RadialVelocityData([0.0, 1.0, 2.0, 3.0], [1.5, -2.0, 3.25, 4.0], [1.0, 1.0, 0.5, 2.0],
                              instrument=["HARPS", "HARPS", "ESPRESSO", "HARPS"])
    for name in ("rv.csv", "rv.ecsv"):
        back = bm.read_radial_velocity(tmp_path / bm.write_radial_velocity(tmp_path / name, d))
        np.testing.assert_array_equal(back.rv, d.rv)
        np.testing.assert_array_equal(back.sigma, d.sigma)
        assert back.instrument == d.instrument
    assert [c.name for c in d.channels()] == ["rv_HARPS", "rv_ESPRESSO"]


def test_an_ecsv_file_in_km_s_is_converted(tmp_path) -> None:
    from astropy.table import Table

    t = Table([[0.0, 1.0, 2.0], [1.0, 2.0, 3.0], [0.001, 0.001, 0.002]],
              names=["time", "rv", "sigma"])
    t["rv"].unit = t["sigma"].unit = "km/s"
    t.write(tmp_path / "rv.ecsv")
    d = bm.read_radial_velocity(tmp_path / "rv.ecsv")
    np.testing.assert_allclose(d.rv, [1000.0, 2000.0, 3000.0])
    t["rv"].unit = "mas"
    t.write(tmp_path / "bad.ecsv", overwrite=True)
    with pytest.raises(bm.DataFileError, match="convertible to m/s"):
        bm.read_radial_velocity(tmp_path / "bad.ecsv")


def test_a_real_format_file_with_gaps_nan_and_blank_lines(tmp_path) -> None:
    p = tmp_path / "rv.csv"
    p.write_text("# HARPS-N, drs 2.3\ntime,rv,sigma,instrument\n0.1,3.2,1.1,HARPN\n"
                 "0.9,nan,1.0,HARPN\n\n1.7,-1.5,0.9,HARPN\n2.2,2.0,,HARPN\n")
    with pytest.raises(bm.DataFileError, match="line 7, column 'sigma': empty cell"):
        bm.read_radial_velocity(p)
    (tmp_path / "nan.csv").write_text("time,rv,sigma\n0.1,3.2,1.1\n0.9,nan,1.0\n")
    with pytest.raises(bm.DataFileError, match="line 3, column 'rv': expected a finite.*"
                       "drop_nan=True"):
        bm.read_radial_velocity(tmp_path / "nan.csv")
    with pytest.warns(UserWarning, match="dropping 2 row"):
        d = bm.read_radial_velocity(p, drop_nan=True)
    np.testing.assert_array_equal(d.times, [0.1, 1.7])
    p.write_text("time,rv,sigma,instrument\n0.1,3.2,1.1,HARPN\n0.9,1.0,1.0,\n")
    with pytest.raises(bm.DataFileError, match="line 3, column 'instrument': empty cell"):
        bm.read_radial_velocity(p)
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(bm.DataFileError, match="empty file"):
        bm.read_radial_velocity(tmp_path / "empty.csv")


def test_bad_rv_input_gets_a_clear_error() -> None:
    t = np.linspace(0.0, 5.0, 20)
    rv = 3.0 * np.sin(t)
    data = bm.RadialVelocityData(t, rv, 1.0)
    with pytest.raises(ValueError, match="expected equatorial_velocity for radial velocities"):
        bm.SurfaceModel(3, P_ROT, radial_velocity=data)
    with pytest.raises(ValueError, match="expected equatorial_velocity >= 0"):
        bm.SurfaceModel(3, P_ROT, radial_velocity=data, equatorial_velocity=-1.0)
    with pytest.raises(ValueError, match="expected equatorial_velocity > 0 .* no rotational"):
        bm.SurfaceModel(3, P_ROT, radial_velocity=data, equatorial_velocity=0.0)
    with pytest.raises(ValueError, match="a number .* or a prior"):
        bm.SurfaceModel(3, P_ROT, radial_velocity=data, equatorial_velocity="fast")
    # km/s given as m/s: by the uncertainties, and by the spread against v_eq
    with pytest.raises(ValueError, match="in km/s"):
        bm.RadialVelocityData(t, rv / 1000.0, 0.001)
    tiny = bm.RadialVelocityData(t, rv / 1000.0, 0.05)
    with pytest.raises(ValueError, match="are the RVs in km/s"):
        bm.SurfaceModel(3, P_ROT, radial_velocity=tiny, equatorial_velocity=5.0)
    with pytest.raises(ValueError, match=r"v_eq = 5 km/s \(the median of its prior\).*km/s"):
        bm.SurfaceModel(3, P_ROT, radial_velocity=tiny, equatorial_velocity=bm.Normal(5.0, 0.5))
    # cm/s given as m/s: a spread no rotation at v_eq makes (a warning: binaries do it)
    huge = bm.RadialVelocityData(t, rv * 1e4, 100.0)
    with pytest.warns(UserWarning, match="more than 3 times .* cm/s or mm/s"):
        bm.SurfaceModel(3, P_ROT, radial_velocity=huge, equatorial_velocity=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bm.SurfaceModel(3, P_ROT, radial_velocity=huge, equatorial_velocity=2.0,
                        components=[bm.KeplerOrbit(astrometry=False, radial_velocity=True)])
    with pytest.raises(ValueError, match="NaN or inf"):
        bm.RadialVelocityData(t, np.where(t > 2, np.nan, rv), 1.0)
    with pytest.raises(ValueError, match="at least one epoch"):
        bm.RadialVelocityData([], [], 1.0)
    with pytest.raises(ValueError, match="one instrument label per RV row"):
        bm.RadialVelocityData(t, rv, 1.0, instrument=["A"] * 3)
    with pytest.raises(ValueError, match="instrument labels as non-empty strings"):
        bm.RadialVelocityData(t, rv, 1.0, instrument=["A"] * 19 + [""])
    with pytest.raises(ValueError, match="sigma > 0"):
        bm.RadialVelocityData(t, rv, 0.0)
    with pytest.raises(ValueError, match="only with kind='rv'"):
        bm.design_matrix(3, 0.1, t, kind="photometry", equatorial_velocity=2.0)
    with pytest.raises(ValueError, match="equatorial_velocity .* for kind='rv'"):
        bm.design_matrix(3, 0.1, t, kind="rv")
    with pytest.raises(ValueError, match="expected RV channels"):
        ast, _, _ = bm.observe(bm.spot(3, 0.3, 0.2, 0.0), 0.2, t, period=P_ROT)
        bm.SurfaceModel(3, P_ROT, astrometry=ast,
                        components=[bm.KeplerOrbit(astrometry=False, radial_velocity=True)])


def test_an_rv_model_survives_its_config() -> None:
    t = np.linspace(0.0, 5.0, 25)
    a = bm.spot(4, 0.3, 0.5, 1.0)
    data = bm.observe_rv(a, 0.3, t, equatorial_velocity=2.0, sigma=0.5, period=P_ROT)
    model = bm.SurfaceModel(4, P_ROT, radial_velocity=data,
                            equatorial_velocity=bm.Normal(2.0, 0.2), convective_blueshift=90.0)
    back = bm.SurfaceModel.from_config(model.config(), model.channels, model.nuisances.columns)
    args = {"beta": 0.3, "lam": 1.0, "gamma": 1.0, "kappa": 1.0, "equatorial_velocity": 2.1}
    assert back.log_evidence(**args) == model.log_evidence(**args)
    p = {q.name: q for q in back.parameters}
    assert p["equatorial_velocity"].fixed is None and p["convective_blueshift"].fixed == 90.0


@pytest.mark.parametrize("L", [3, 5])
def test_rv_matches_jaxoplanet_surface_radial_velocity(rng, L) -> None:
    """The peer: jaxoplanet.starry's ``surface_radial_velocity``, in the jax environment of the
    light-curve test (skipped without it).  Mapping: starry's map y is ``bm.to_starry``'s,
    inc = pi/2 - beta, theta = omega (t - t0); its v_eq = 2 pi radius / period in the units it
    is given, taken here as km/s; it returns the exact RV (divided by the flux) times the map's
    amplitude y_00, so the reference is divided by y_00."""
    pytest.importorskip("jaxoplanet")
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxoplanet.starry import Surface, Ylm
    from jaxoplanet.starry.doppler import surface_radial_velocity

    period, t0 = 1.7, 0.3
    y = 0.3 * rng.normal(size=(L + 1) ** 2) / (1.0 + np.repeat(np.arange(L + 1),
                                                               2 * np.arange(L + 1) + 1))
    y[0] = 1.7
    times = np.sort(rng.uniform(-2.0, 4.0, 25))
    for beta, u in ((0.3, ()), (-0.7, (0.4, 0.2)), (1.2, (0.5,)), (-1.4, ())):
        surface = Surface(y=Ylm.from_dense(y, normalize=False), inc=np.pi / 2 - beta, u=u,
                          period=period, phase=-2 * np.pi * t0 / period, radius=0.8)
        theta = surface.rotational_phase(times)
        ref = np.asarray(jax.vmap(lambda th, s=surface: surface_radial_velocity(s, theta=th))(
            theta)) / y[0]
        a = bm.from_starry(y)
        kw = {"limb_darkening": u}
        rv = bm.observables(a, beta, times, period, t0, kind="rv",
                            equatorial_velocity=float(surface.veq), **kw) \
            / bm.observables(a, beta, times, period, t0, kind="photometry", **kw)
        assert np.ptp(ref) > 1e-2
        np.testing.assert_allclose(rv / 1000.0, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))


def test_the_mass_functions_follow_keplers_third_law() -> None:
    """In SI from Kepler's third law (a³ = G(M + m)P²/4π², the star's orbit a m/(M + m)):
    K, then m sin i back from the spectroscopic mass function, and K from the astrometric a₀."""
    G_M_SUN, AU, DAY = 1.3271244e20, 1.495978707e11, 86400.0
    for M, m, P, e, inc in [(1.0, 1e-3, 4332.6, 0.048, np.pi / 2), (0.3, 3e-5, 11.2, 0.1, 1.0),
                            (1.1, 0.05, 300.0, 0.6, 0.3)]:
        a = np.cbrt(G_M_SUN * (M + m) * (P * DAY) ** 2 / (4 * np.pi**2))
        a_star = a * m / (M + m)
        K = 2 * np.pi * a_star * np.sin(inc) / (P * DAY * np.sqrt(1 - e**2))
        f = bm.rv_mass_function(K, P, e)
        assert f == pytest.approx((m * np.sin(inc)) ** 3 / (M + m) ** 2, rel=1e-12)
        assert bm.solve_mass_function(f / np.sin(inc) ** 3, M) == pytest.approx(m, rel=1e-10)
        plx = 25.0  # mas: a₀ = a_star [AU] × ϖ
        a0 = a_star / AU * plx
        assert bm.rv_semi_amplitude(a0, inc, plx, P, e) == pytest.approx(K, rel=1e-12)
        assert bm.planet_mass(a0, plx, P, M) == pytest.approx(m, rel=1e-10)
    assert np.isnan(bm.solve_mass_function(-1.0, 1.0))
    assert bm.rv_mass_function(12.5, 4332.6, 0.048) == pytest.approx(  # Jupiter: ~1 M_Jup
        (1 / 1047.57) ** 3, rel=0.05)


def test_the_orbit_on_the_sky_and_in_rv_is_one_orbit_in_space() -> None:
    """The star's orbit built in space (x north, y east, z away from us, the visual-binary
    convention), its sky offsets and the derivative of z: the Thiele–Innes offsets and
    orbit_rv, with K from a₀, i and ϖ, and the same ω."""
    P, e, M0, a0, inc, node, peri, plx = 37.0, 0.4, 0.8, 0.9, 1.1, 0.6, 2.3, 40.0
    t = np.linspace(0.0, 2 * P, 301)
    ti = bm.thiele_innes(a0, inc, node, peri)
    K = float(bm.rv_semi_amplitude(a0, inc, plx, P, e))
    orbit = {"orbital_period": P, "eccentricity": e, "mean_anomaly": M0}

    def position(tt: np.ndarray) -> tuple:
        E = np.array([_kepler(M0 + 2 * np.pi * tk / P, e) for tk in tt])
        nu = 2 * np.arctan2(np.sqrt(1 + e) * np.sin(E / 2), np.sqrt(1 - e) * np.cos(E / 2))
        r = a0 * (1 - e * np.cos(E))
        u = nu + peri
        north = r * (np.cos(u) * np.cos(node) - np.sin(u) * np.sin(node) * np.cos(inc))
        east = r * (np.cos(u) * np.sin(node) + np.sin(u) * np.cos(node) * np.cos(inc))
        return east, north, r * np.sin(u) * np.sin(inc)

    east, north, _ = position(t)
    da, dd = bm.model.orbits.orbit_offsets(t, {**orbit, "thiele_innes": ti})
    np.testing.assert_allclose(da, east, atol=1e-12)
    np.testing.assert_allclose(dd, north, atol=1e-12)
    h = 1e-4  # days; z in mas → m via 1 AU per ϖ mas
    dz = (position(t + h)[2] - position(t - h)[2]) / (2 * h) * 1.495978707e11 / plx / 86400.0
    rv = bm.orbit_rv(t, {**orbit, "semi_amplitude": K, "periastron": peri})
    np.testing.assert_allclose(rv, dz, atol=1e-6 * K)


def test_one_planet_seen_by_astrometry_and_rv_gives_consistent_channels() -> None:
    """A planet moving both the along-scan abscissae and the RV: the fit keeps the two sets of
    constants apart, and the consistency draws say one orbit explains both (ω the same modulo
    180°, K over the astrometric K near 1), with the mass from K and i_orb near the truth."""
    from bayesmap.output.planets import planet_posterior

    rng = np.random.default_rng(21)
    P, e, M0, a0, inc, node, peri, plx, Ms = 210.0, 0.3, 1.2, 0.5, 1.0, 0.7, 2.0, 12.0, 1.0
    t, psi, fpar = bm.gaia_scan_law(n_pairs=50, rng=rng)
    ti = bm.thiele_innes(a0, inc, node, peri)
    orbit = {"orbital_period": P, "eccentricity": e, "mean_anomaly": M0}
    da, dd = bm.model.orbits.orbit_offsets(t, {**orbit, "thiele_innes": ti})
    w = da * np.sin(psi) + dd * np.cos(psi) + 4.0 * np.sin(psi) - 3.0 * np.cos(psi) + plx * fpar
    scan = bm.AlongScanData(t, w + 0.01 * rng.standard_normal(t.size), 0.01, psi,
                            parallax_factor=fpar, unit="mas")
    K = float(bm.rv_semi_amplitude(a0, inc, plx, P, e))
    t_rv = np.sort(rng.uniform(0.0, 600.0, 40))
    rv = bm.observe_rv(np.eye(16)[0] * 3.5, 0.4, t_rv, equatorial_velocity=2.0, sigma=2.0,
                       period=3.1, rng=3, offset=12.0,
                       orbits=[{**orbit, "semi_amplitude": K, "periastron": peri}])
    comp = bm.KeplerOrbit(1, (100.0, 400.0), thiele_innes_sd=1.0, radial_velocity=True,
                          semi_amplitude_sd=3 * K)
    model = bm.SurfaceModel(3, 3.1, along_scan=scan, angular_radius=0.3, radial_velocity=rv,
                            equatorial_velocity=2.0, components=[comp])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=20, nsteps=250, seed=4, progress=False,
                        priors={"orbital_period": bm.Normal(P, 2.0),
                                "eccentricity": bm.Uniform(0.2, 0.4)})
    d = planet_posterior(res, stellar_mass=bm.Normal(Ms, 0.02), max_draws=200)[1]
    assert np.median(d["semi_amplitude"]) == pytest.approx(K, rel=0.05)
    assert np.median(d["periastron_rv_deg"]) == pytest.approx(np.degrees(peri), abs=5.0)
    assert abs(np.median(d["periastron_difference_deg"])) < 5.0
    assert np.median(d["semi_amplitude_ratio"]) == pytest.approx(1.0, abs=0.1)
    m_true = float(bm.planet_mass(a0, plx, P, Ms))
    assert np.median(d["mass_rv_mjup"]) * bm.output.planets.JUPITER_MASS == pytest.approx(
        m_true, rel=0.1)
    # sin i = 1 in the mass function: m sin i is a little above m_true sin i
    assert np.median(d["msini"]) == pytest.approx(m_true * np.sin(inc), rel=0.1)


def test_the_cli_fits_a_planet_on_rv_and_reports_its_minimum_mass(tmp_path, capsys) -> None:
    import re

    from bayesmap.cli import commands as cli

    rng = np.random.default_rng(5)
    times = np.sort(rng.uniform(0.0, 120.0, 70))
    orbit = {"orbital_period": 17.0, "eccentricity": 0.2, "mean_anomaly": 1.0,
             "semi_amplitude": 6.0, "periastron": 1.2}
    data = bm.observe_rv(bm.spot(3, 0.3, 0.6, 1.0, contrast=0.5), 0.5, times,
                         equatorial_velocity=3.0, sigma=1.0, period=3.0, orbits=[orbit], rng=2,
                         offset=5.0)
    bm.write_radial_velocity(tmp_path / "rv.csv", data)
    out = tmp_path / "run"
    argv = ["fit", "--rv", str(tmp_path / "rv.csv"), "--equatorial-velocity", "3", "--L", "3",
            "--period", "3", "--out", str(out), "--nsteps", "100", "--nwalkers", "20",
            "--planets", "1", "--prior", "orbital_period=normal:17,0.3",
            "--semi-amplitude-sd", "20"]
    assert cli.main(argv) == 0
    assert cli.main(["report", str(out)]) == 0  # the run reloads
    page = re.sub(r"<[^>]+>", " ", (out / "report.html").read_text())
    assert "minimum mass m sin i [M_Jup]" in page and "RV semi-amplitude K [m/s]" in page
    assert re.search(r"rv_offset\s+m/s", page)  # the offset in the RV's unit
    assert "Thiele–Innes" not in page.split("Planets")[1].split("Where the period")[0]
    K = [float(v) for v in re.search(r"RV semi-amplitude K \[m/s\]\s+([\d.]+)\s+([\d.]+)\s+"
                                     r"([\d.]+)", page).groups()]
    assert K[1] < 6.0 < K[2]
    capsys.readouterr()
    # the RV needs v_eq; v_eq needs the RV
    assert cli.main(["fit", "--rv", str(tmp_path / "rv.csv"), "--L", "2", "--period", "3",
                     "--out", str(tmp_path / "y")]) == 2
    assert "expected --equatorial-velocity V (km/s" in capsys.readouterr().err
    _, phot, _ = bm.observe(bm.spot(2, 0.3, 0.6, 1.0), 0.5, times, period=3.0, rng=1)
    bm.write_photometry(tmp_path / "ph.csv", phot)
    assert cli.main(["fit", "--photometry", str(tmp_path / "ph.csv"), "--L", "2", "--period",
                     "3", "--equatorial-velocity", "3", "--out", str(tmp_path / "z")]) == 2
    assert "only with --rv FILE" in capsys.readouterr().err


def test_a_sky_fit_with_rvs_and_a_sampled_velocity_gets_its_report(tmp_path) -> None:
    """Along-scan astrometry with RVs, v_eq and δV_c sampled: every figure is drawn (the
    along-scan residuals' design takes every argument of the model)."""
    rng = np.random.default_rng(8)
    a = bm.spot(3, 0.4, 0.5, 1.0, contrast=0.6)
    t, psi, fpar = bm.gaia_scan_law(n_pairs=25, rng=rng)
    scan = bm.observe_along_scan(a, 0.5, t, psi, position_angle=1.0, angular_radius=0.4,
                                 sigma=0.005, period=3.0, parallax_factor=fpar, rng=1)
    rv = bm.observe_rv(a, 0.5, np.sort(rng.uniform(0, 30, 30)), equatorial_velocity=4.0,
                       sigma=1.0, period=3.0, rng=2)
    model = bm.SurfaceModel(3, 3.0, along_scan=scan, angular_radius=0.4, radial_velocity=rv,
                            equatorial_velocity=bm.Normal(4.0, 0.3),
                            convective_blueshift=bm.Uniform(0.0, 100.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.sample(model, nwalkers=20, nsteps=40, seed=1, progress=False)
        bm.write_report(res, tmp_path / "run")
    for name in ("along_scan.png", "data_fit.png", "report.html", "posterior.nc"):
        assert (tmp_path / "run" / name).stat().st_size > 0


def test_a_misfit_with_less_than_one_degree_of_freedom_is_not_judged() -> None:
    from bayesmap.output.diagnostics import ChannelMisfit

    m = ChannelMisfit("rv", "rv", 1, 6e-7, 1e-9, None)
    assert m.verdict() == ""
    assert ChannelMisfit("rv", "rv", 40, 30.0, 300.0, None).verdict() == "too large"


def test_walkers_near_a_periodic_bound_wrap_instead_of_piling_on_it() -> None:
    """The RV planet whose evidence peaks at M₀ ≈ 0 (seen in the M-dwarf study): the best
    candidates sit at M₀ slightly below 0; clipped to the prior's [0, 2π) they all became 0 and
    emcee refused the ensemble ('large condition number').  Wrapped, they stay distinct."""
    from bayesmap.inference import sampling as S

    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(0.0, 60.0, 40))
    orbit = {"orbital_period": 9.0, "eccentricity": 0.1, "mean_anomaly": 0.0,
             "semi_amplitude": 30.0, "periastron": 0.5}
    data = bm.observe_rv(np.eye(4)[0], 0.5, times, equatorial_velocity=2.0, sigma=0.5,
                         period=3.0, orbits=[orbit], rng=1)
    comp = bm.KeplerOrbit(1, (3.0, 30.0), astrometry=False, radial_velocity=True,
                          semi_amplitude_sd=50.0)
    model = bm.SurfaceModel(1, 3.0, radial_velocity=data, equatorial_velocity=2.0,
                            components=[comp])
    space = bm.ParameterSpace.create(model.parameters, fixed={"beta": 0.5, "log10_lam": 0.0,
                                                               "kappa": 2.0, "gamma": 1.0})
    start = S._initial_state(S._Target(model, space), 24, np.random.default_rng(0))
    m0 = start[:, space.free.index("mean_anomaly")]
    assert np.all((m0 >= 0) & (m0 < 2 * np.pi))
    assert np.unique(m0).size == 24
    # the walkers are near M₀ = 0 on both sides of the bound
    assert np.mean(np.minimum(m0, 2 * np.pi - m0) < 0.5) > 0.9
