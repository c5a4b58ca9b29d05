"""bayesmap: Bayesian stellar surface maps from astrometric jitter, light curves and RVs.

The public API (the contract in ``shared/CONVENTIONS.md``) and what a user calls are
re-exported here, with the interfaces of the model's parts (:class:`ChannelKind`,
:class:`MapPrior`, :class:`LinearComponent` and their ``register_*`` functions).
Forward-model internals stay in their modules, e.g.
``bm.forward.sinusoids``, ``bm.forward.projected_design``, ``bm.forward.complex_sensitivity``.
"""

from bayesmap._version import __version__
from bayesmap.data.channels import (
    AliasingWarning,
    AlongScanData,
    AstrometricData,
    Channel,
    PhotometricData,
    RadialVelocityData,
)
from bayesmap.data.files import (
    DataFileError,
    read_astrometry,
    read_photometry,
    read_radial_velocity,
    write_astrometry,
    write_photometry,
    write_radial_velocity,
)
from bayesmap.data.gaia import read_gaia_epoch_astrometry
from bayesmap.forward import design as forward
from bayesmap.forward.design import design_matrix, observables
from bayesmap.forward.identifiability import (
    decompose,
    nullity,
    rank,
    rank_by_counting,
    rank_formula,
)
from bayesmap.inference import results
from bayesmap.inference.gridmap import GridMAP, evidence_curve, grid_map
from bayesmap.inference.results import RunFileError, SampleResult, load, save, to_inference_data
from bayesmap.inference.sampling import BackendMismatchError, ShortChainWarning, sample
from bayesmap.model import parameters, photocentre
from bayesmap.model.components import LinearComponent, register_component
from bayesmap.model.kinds import ChannelKind, Term, register_kind
from bayesmap.model.orbits import (
    KeplerOrbit,
    campbell,
    eccentric_anomaly,
    orbit_modes,
    orbit_rv,
    planet_mass,
    rv_mass_function,
    rv_semi_amplitude,
    solve_mass_function,
    thiele_innes,
)
from bayesmap.model.parameters import (
    PARAMETERS,
    Cosine,
    LogUniform,
    Normal,
    Parameter,
    ParameterSpace,
    Uniform,
)
from bayesmap.model.photocentre import RelinearizedModel, map_parameters, relinearize
from bayesmap.model.priors import GMRFPrior, MapPrior, prior_variance, register_prior
from bayesmap.model.surface import Posterior, SurfaceModel
from bayesmap.output import plots
from bayesmap.output.report import render_report, write_report
from bayesmap.output.summaries import (
    MapPosterior,
    RunSummary,
    corner_plot,
    map_posterior,
    summarize,
    summary,
)
from bayesmap.sim import jitter
from bayesmap.sim.simulate import (
    gaia_scan_law,
    gmrf,
    observe,
    observe_along_scan,
    observe_rv,
    spot,
    spots,
)
from bayesmap.sphere import harmonics, interop, kernels, rotation
from bayesmap.sphere.harmonics import (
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
from bayesmap.sphere.interop import from_starry, to_starry
from bayesmap.sphere.rotation import wigner_d, wigner_d_derivative
from bayesmap.sphere.spots import darkest_point

__all__ = [
    "PARAMETERS",
    "AliasingWarning",
    "AlongScanData",
    "AstrometricData",
    "BackendMismatchError",
    "Channel",
    "ChannelKind",
    "Cosine",
    "DataFileError",
    "GMRFPrior",
    "GridMAP",
    "KeplerOrbit",
    "LinearComponent",
    "LogUniform",
    "MapPosterior",
    "MapPrior",
    "Normal",
    "Parameter",
    "ParameterSpace",
    "PhotometricData",
    "Posterior",
    "RadialVelocityData",
    "RelinearizedModel",
    "RunFileError",
    "RunSummary",
    "SampleResult",
    "ShortChainWarning",
    "SurfaceModel",
    "Term",
    "Uniform",
    "__version__",
    "basis",
    "campbell",
    "complex_to_real",
    "corner_plot",
    "darkest_point",
    "decompose",
    "degrees_orders",
    "design_matrix",
    "eccentric_anomaly",
    "evaluate",
    "evaluate_grid",
    "evidence_curve",
    "expand",
    "forward",
    "from_starry",
    "gaia_scan_law",
    "gmrf",
    "grid_map",
    "harmonics",
    "index",
    "interop",
    "jitter",
    "kernels",
    "lat_lon_grid",
    "load",
    "map_parameters",
    "map_posterior",
    "n_coeffs",
    "nullity",
    "observables",
    "observe",
    "observe_along_scan",
    "observe_rv",
    "orbit_modes",
    "orbit_rv",
    "parameters",
    "photocentre",
    "planet_mass",
    "plots",
    "prior_variance",
    "rank",
    "rank_by_counting",
    "rank_formula",
    "read_astrometry",
    "read_gaia_epoch_astrometry",
    "read_photometry",
    "read_radial_velocity",
    "real_to_complex",
    "register_component",
    "register_kind",
    "register_prior",
    "relinearize",
    "render_report",
    "results",
    "rotation",
    "rv_mass_function",
    "rv_semi_amplitude",
    "sample",
    "save",
    "solve_mass_function",
    "spot",
    "spots",
    "summarize",
    "summary",
    "thiele_innes",
    "to_inference_data",
    "to_starry",
    "wigner_d",
    "wigner_d_derivative",
    "write_astrometry",
    "write_photometry",
    "write_radial_velocity",
    "write_report",
]
