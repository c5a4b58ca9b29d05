"""bayesmap: Bayesian stellar surface maps from astrometric jitter and light curves.

The public API (the contract in ``shared/CONVENTIONS.md``) is re-exported here.
"""

from bayesmap import jitter
from bayesmap.data import AliasingWarning, AstrometricData, Channel, PhotometricData
from bayesmap.forward import (
    complex_sensitivity,
    complex_sinusoids,
    design_matrix,
    design_matrix_gradient,
    factorized,
    projected_design,
    sensitivity,
    sinusoids,
)
from bayesmap.harmonics import (
    basis,
    complex_to_real,
    degrees_orders,
    evaluate,
    evaluate_grid,
    expand,
    index,
    lat_lon_grid,
    n_coeffs,
    real_to_complex,
)
from bayesmap.identifiability import decompose, nullity, rank, rank_by_counting, rank_formula
from bayesmap.kernels import kernel
from bayesmap.linear import GridMAP, Posterior, SurfaceModel, evidence_curve, grid_map
from bayesmap.prior import prior_variance
from bayesmap.rotation import wigner_d, wigner_d_derivative
from bayesmap.sampling import SampleResult, ShortChainWarning, sample
from bayesmap.simulate import gmrf, observe, spot, spots
from bayesmap.summaries import MapPosterior, corner_plot, map_posterior, summary, to_inference_data

__version__ = "0.1.0"

__all__ = [
    "AliasingWarning",
    "AstrometricData",
    "Channel",
    "GridMAP",
    "MapPosterior",
    "PhotometricData",
    "Posterior",
    "SampleResult",
    "ShortChainWarning",
    "SurfaceModel",
    "basis",
    "complex_sensitivity",
    "complex_sinusoids",
    "complex_to_real",
    "corner_plot",
    "decompose",
    "degrees_orders",
    "design_matrix",
    "design_matrix_gradient",
    "evaluate",
    "evaluate_grid",
    "evidence_curve",
    "expand",
    "factorized",
    "gmrf",
    "grid_map",
    "index",
    "jitter",
    "kernel",
    "lat_lon_grid",
    "map_posterior",
    "n_coeffs",
    "nullity",
    "observe",
    "prior_variance",
    "projected_design",
    "rank",
    "rank_by_counting",
    "rank_formula",
    "real_to_complex",
    "sample",
    "sensitivity",
    "sinusoids",
    "spot",
    "spots",
    "summary",
    "to_inference_data",
    "wigner_d",
    "wigner_d_derivative",
]
