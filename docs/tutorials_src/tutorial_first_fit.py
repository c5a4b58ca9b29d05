"""
A first fit: one spotted star, astrometry and photometry
========================================================

Simulate the paper's example star (a 20° spot at latitude 35°, seen at β = 52°), fit its
astrometric jitter and light curve jointly, and look at the map's posterior and the
inclination.  The map is marginalised analytically; emcee samples β and the prior's
hyperparameters.  (A short chain for the build: use ``nsteps=2000`` for results.)
"""

import numpy as np

import bayesmap as bm

L, beta_true = 6, np.radians(52)
truth = bm.spot(L, radius=0.35, lat=np.radians(35), lon=0.3, contrast=0.7)
t = np.sort(np.random.default_rng(1).uniform(0, 3, 100))  # three rotations, P = 1
astrometry, photometry, _ = bm.observe(truth, beta_true, t, period=1.0, snr=50, rng=2)
model = bm.SurfaceModel(L, period=1.0, astrometry=astrometry, photometry=photometry)
result = bm.sample(model, nwalkers=24, nsteps=400, seed=3, progress=False)

# %%
# The inclination and the hyperparameters
# ---------------------------------------
# ``bm.summary`` is arviz's table of the sampled parameters.
print(bm.summary(result)[["mean", "sd", "hdi_5%", "hdi_95%"]])
beta = result.draws(flat=True)["beta"]
print(f"beta = {np.degrees(np.median(beta)):.1f} deg (truth {np.degrees(beta_true):.1f})")

# %%
# The map: posterior mean and standard deviation
# ----------------------------------------------
# One exact draw of the coefficients per kept sample gives the mixture posterior of the
# surface, and the spot's position with its interval.
post = bm.map_posterior(result, n_samples=200)
print("spot latitude, longitude [deg]:", post.interval(0.9))
bm.plots.plot_map_posterior(post, truth=truth)
