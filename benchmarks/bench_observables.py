"""The forward path ``bm.observables`` against ``design_matrix @ coeffs`` and jaxoplanet.starry,
in one run.

Usage (jaxoplanet is optional; without it the jaxoplanet column is skipped)::

    /work/venv-jax/bin/python benchmarks/bench_observables.py [--quick]
        [--out benchmarks/output/observables.json]

Issue 10, item 5(c).  L = 10, β = 0.6, N = 1000 times (also 100 and 10 000), a random map:

* ``design_matrix``: ``design_matrix(..., "astrometry") @ s`` plus
  ``design_matrix(..., "photometry") @ s`` (the photocentre plus the light curve, as the
  simulators compute them today), and the flux alone;
* ``observables``: the same two through ``bm.observables`` (no design matrix), and the flux alone;
* jaxoplanet.starry: ``surface_light_curve`` vmapped over the rotation phase and jitted, the
  surface and phases passed as arguments (a map in a fit changes); its first call (trace and
  compile) is reported separately, and every later call waits for the result
  (``block_until_ready``).  float64 (``jax_enable_x64``), XLA's default threads.

bayesmap runs with one BLAS thread (threadpoolctl), as the package does in its own loops.
Each figure is the best of 7 samples, each a loop of calls lasting at least 0.2 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np
from threadpoolctl import threadpool_limits

import bayesmap as bm

L, BETA, PERIOD = 10, 0.6, 1.3


def best(fn, min_sample=0.2, repeats=7):
    fn()
    t = time.perf_counter()
    fn()
    n = max(1, int(min_sample / max(time.perf_counter() - t, 1e-7)))
    out = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        out = min(out, (time.perf_counter() - t) / n)
    return out


def jaxoplanet_flux(s, times):
    """(compile seconds, seconds per call, flux) of jaxoplanet.starry for the same star, or None."""
    try:
        import jax
        import jax.numpy as jnp
        from jaxoplanet.starry import Surface, Ylm
        from jaxoplanet.starry.light_curves import surface_light_curve
    except ImportError:
        return None
    jax.config.update("jax_enable_x64", True)
    # starry's basis differs from bayesmap's (shared/CONVENTIONS.md); the cost does not depend on it
    data = {(l, m): float(s[l * l + l + m]) for l in range(L + 1) for m in range(-l, l + 1)}
    data[(0, 0)] = 1.0
    surf = Surface(y=Ylm(data), inc=np.pi / 2 - BETA, period=PERIOD)
    theta = jnp.asarray(2 * np.pi * times / PERIOD)
    f = jax.jit(lambda sf, th: jax.vmap(lambda one: surface_light_curve(sf, theta=one))(th))
    t = time.perf_counter()
    flux = f(surf, theta).block_until_ready()
    compile_s = time.perf_counter() - t
    return compile_s, best(lambda: f(surf, theta).block_until_ready()), np.asarray(flux)


def time_bayesmap(s, t):
    """Seconds per call of the design-matrix route and of bm.observables, one BLAS thread."""
    with threadpool_limits(limits=1, user_api="blas"):
        dm_both = best(lambda: (bm.design_matrix(L, BETA, t, PERIOD) @ s,
                                bm.design_matrix(L, BETA, t, PERIOD, kind="photometry") @ s))
        ob_both = best(lambda: (bm.observables(s, BETA, t, PERIOD),
                                bm.observables(s, BETA, t, PERIOD, kind="photometry")))
        dm_flux = best(lambda: bm.design_matrix(L, BETA, t, PERIOD, kind="photometry") @ s)
        ob_flux = best(lambda: bm.observables(s, BETA, t, PERIOD, kind="photometry"))
        diff = max(float(np.max(np.abs(bm.design_matrix(L, BETA, t, PERIOD, kind=k) @ s
                                       - bm.observables(s, BETA, t, PERIOD, kind=k))))
                   for k in ("astrometry", "photometry"))
    return {"L": L, "N": t.size, "design_matrix_xy_flux_s": dm_both,
            "observables_xy_flux_s": ob_both, "design_matrix_flux_s": dm_flux,
            "observables_flux_s": ob_flux, "max_abs_diff": diff,
            "speedup_xy_flux": dm_both / ob_both, "speedup_flux": dm_flux / ob_flux}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    s = 0.05 * rng.normal(size=bm.n_coeffs(L))
    s[0] = 2 * np.sqrt(np.pi)
    rows = []
    for N in ((1000,) if args.quick else (100, 1000, 10000)):
        t = np.sort(rng.uniform(0, 20, N))
        row = time_bayesmap(s, t)
        jx = jaxoplanet_flux(s, t)
        if jx is not None:
            row.update({"jaxoplanet_compile_s": jx[0], "jaxoplanet_flux_s": jx[1],
                        "jaxoplanet_over_observables_flux": jx[1] / row["observables_flux_s"],
                        "jaxoplanet_over_observables_xy_flux":
                            jx[1] / row["observables_xy_flux_s"]})
        rows.append(row)
        print({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
    meta = {"python": platform.python_version(), "numpy": np.__version__, "cpus": os.cpu_count(),
            "load": os.getloadavg(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    if args.out:
        os.makedirs(os.path.dirname(args.out), exist_ok=True)
        with open(args.out, "w") as fh:
            json.dump({"machine": meta, "rows": rows}, fh, indent=1)
    print(meta)


if __name__ == "__main__":
    main()
