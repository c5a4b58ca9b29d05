"""A Gaia-DR4-like nearby M dwarf with a 30% R★ spot, seen by a future sub-µas mission.

The star: R = 0.3 R☉ at 5 pc (θ★ = 0.279 mas), rotation period 3.1 d, inclination
i = 118° (β = −28°: the south pole toward us), spin axis at position angle Ω = 115°,
parallax 200 mas and a proper motion of (350, −600) mas/yr.  One dark spot of radius
0.3 R★ at latitude −30°.  Along-scan data on a Gaia-like scan pattern
(``bm.gaia_scan_law``: 60 transit pairs over 5 years) with 0.5 µas noise, and a light
curve at the same epochs with 2e-4 noise.  Three fits, each with emcee over β, Ω and the
hyperparameters, the map and the five astrometric nuisances marginalised:

* photometry alone: Ω unconstrained, β and −β equally likely (CONVENTIONS.md);
* along-scan astrometry alone;
* both together.

Found (2000 steps, seed 0): photometry gives P(β < 0) = 0.50 and a flat Ω; along-scan
astrometry alone finds the sign of β (P = 0.96) but keeps a second Ω mode 180° away
(exact: a bright spot at Ω + π moves the photocentre as this dark one does); joint data
give β = −27.7° [−29.6°, −25.8°] (truth −28°) and Ω = 117° (truth 115°), and the
parallax to 1e-4 mas.

    PYTHONPATH=. python examples/h_gaia_mdwarf.py [--out DIR] [--fast]
"""

from __future__ import annotations

import warnings

import _common as C
import numpy as np

import bayesmap as bm
from bayesmap.output import summaries

THETA = 0.3 * 6.957e8 / (5 * 3.0857e16) * 206264806.2  # mas
BETA, OMEGA, PERIOD, L = np.radians(-28.0), np.radians(115.0), 3.1, 6
MOTION = {"ra_offset": 0.8, "dec_offset": -1.2, "parallax": 200.0, "pmra": 350.0, "pmdec": -600.0}


def simulate(seed: int = 0) -> tuple[bm.AlongScanData, bm.PhotometricData, np.ndarray]:
    rng = np.random.default_rng(seed)
    t, psi, fpar = bm.gaia_scan_law(1826.0, n_pairs=60, ecliptic_latitude=0.6, rng=rng)
    coeffs = bm.spot(L, 0.3, np.radians(-30.0), 0.4, contrast=0.6)
    scan = bm.observe_along_scan(coeffs, BETA, t, psi, position_angle=OMEGA, angular_radius=THETA,
                                 sigma=5e-4, parallax_factor=fpar, period=PERIOD,
                                 astrometric=MOTION, rng=rng,
                                 # the linear observable its README numbers were made with
                                 photocentre="linear")
    f = bm.design_matrix(L, BETA, t, period=PERIOD, kind="photometry") @ coeffs
    phot = bm.PhotometricData(t, f + 2e-4 * rng.standard_normal(t.size), 2e-4)
    return scan, phot, coeffs


def fit(model: bm.SurfaceModel, nsteps: int, seed: int) -> bm.SampleResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bm.ShortChainWarning)
        return bm.sample(model, nwalkers=24, nsteps=nsteps, seed=seed, progress=False)


def main(argv: list[str] | None = None) -> None:
    args = C.cli(__doc__, argv)
    nsteps = 200 if args.fast else 2000
    scan, phot, _ = simulate()
    models = {
        "photometry": bm.SurfaceModel(L, PERIOD, photometry=phot, sky_orientation=True),
        "along-scan": bm.SurfaceModel(L, PERIOD, along_scan=scan, angular_radius=THETA),
        "joint": bm.SurfaceModel(L, PERIOD, along_scan=scan, photometry=phot, angular_radius=THETA),
    }
    print(f"theta* = {THETA:.3f} mas, N = {len(scan)} along-scan epochs, "
          f"true beta = {np.degrees(BETA):.0f} deg, "
          f"Omega = {np.degrees(OMEGA):.0f} deg; emcee 24 walkers x {nsteps} steps")
    print(f"{'data':<11} {'beta [deg] 5/50/95%':>24} {'P(beta<0)':>9} "
          f"{'Omega [deg] circ. mean':>22} {'parallax [mas]':>16}")
    results = {}
    for k, (name, model) in enumerate(models.items()):
        res = fit(model, nsteps, seed=k)
        results[name] = res
        d = res.draws(flat=True)
        b = np.degrees(np.percentile(d["beta"], [5, 50, 95]))
        om = np.degrees(np.angle(np.mean(np.exp(1j * d["position_angle"])))) % 360
        plx = ""
        if model.nuisances.size:
            s = summaries.nuisance_summary(res, max_draws=100)
            assert s is not None
            plx = f"{s['parallax'][0]:.4f} ± {s['parallax'][1]:.1e}"
        print(f"{name:<11} {b[0]:7.1f} {b[1]:7.1f} {b[2]:7.1f}      "
              f"{np.mean(d['beta'] < 0):8.2f} {om:22.1f} {plx:>16}")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10.0, 3.8), layout="constrained")
    for name, res in results.items():
        d = res.draws(flat=True)
        axes[0].hist(np.degrees(d["beta"]), bins=60, range=(-90, 90), histtype="step", density=True,
                     label=name)
        axes[1].hist(np.degrees(d["position_angle"]), bins=72, range=(0, 360), histtype="step",
                     density=True, label=name)
    axes[0].axvline(np.degrees(BETA), color="k", ls=":", label="truth")
    axes[1].axvline(np.degrees(OMEGA), color="k", ls=":")
    axes[0].set_xlabel(r"sub-observer latitude $\beta$ [deg] ($\beta<0$: south pole toward us)")
    axes[1].set_xlabel(r"position angle $\Omega$ [deg], north through east")
    axes[0].legend(fontsize=8)
    fig.suptitle("M dwarf at 5 pc, 30% R★ spot, 0.5 µas along-scan noise: "
                 "what each data set constrains", fontsize=10)
    C.save(fig, args.out / "gaia_mdwarf.png")


if __name__ == "__main__":
    main()
