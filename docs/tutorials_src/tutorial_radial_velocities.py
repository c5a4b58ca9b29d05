"""
Radial velocities as a third channel
====================================

The spots' RV is v_eq cos β X(t)/F(t): the astrometric X moment of the same surface.  Here
a spotted M dwarf is seen in photometry and in RVs, v_eq is known to 5% and sampled, and
the fit predicts the star's RV jitter.  (A short chain for the build.)
"""

import numpy as np

import bayesmap as bm

L, beta_true, period, v_eq = 5, 0.6, 3.0, 8.4  # km/s
truth = bm.spot(L, radius=0.3, lat=0.5, lon=1.0, contrast=0.6)
rng = np.random.default_rng(4)
t_phot = np.arange(0.0, 27.0, 1 / 12)
flux = bm.observables(truth, beta_true, t_phot, period, kind="photometry")
photometry = bm.PhotometricData(t_phot, flux + 5e-4 * rng.standard_normal(t_phot.size), 5e-4)
t_rv = np.sort(rng.uniform(0.0, 40.0, 35))
rv = bm.observe_rv(truth, beta_true, t_rv, equatorial_velocity=v_eq, sigma=1.0,
                   period=period, offset=-12.0, rng=5)

model = bm.SurfaceModel(L, period, photometry=photometry, radial_velocity=rv,
                        equatorial_velocity=bm.Normal(v_eq, 0.05 * v_eq))
result = bm.sample(model, nwalkers=24, nsteps=400, seed=6, progress=False)
print(bm.summary(result)[["mean", "sd", "hdi_5%", "hdi_95%"]])

# %%
# The data and the posterior predictive
# -------------------------------------
# Each channel against the rotational phase, with the 90% band of 60 exact draws.
bm.plots.plot_data_fit(result, n_draws=60, seed=7)

# %%
# The RV offset, marginalised with the map
# ----------------------------------------
from bayesmap.output.summaries import nuisance_summary

mean, sd, lo, hi = nuisance_summary(result, max_draws=100)["rv_offset"]
print(f"rv_offset = {mean:.2f} ± {sd:.2f} m/s (truth -12)")
