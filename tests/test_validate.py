"""bayesmap.util.validate: complex input is refused, never silently truncated to its real part."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.util import validate as _validate

COMPLEX_ARRAYS = [
    np.array([1.0 + 0.0j, 2.0 + 0.0j]),  # zero imaginary part: refused all the same
    np.array([1.0 + 2.0j, 2.0]),
    np.array([1.0, 2.0], dtype=np.complex64),
    [1.0, 2.0j],
    np.array([1.0, np.complex128(2.0)], dtype=object),
    np.complex128(1.0),
]
COMPLEX_SCALARS = [1 + 2j, 1 + 0j, np.complex128(1.0 + 2.0j), np.complex64(3.0),
                   np.array(1.0 + 0.0j)]


@pytest.fixture(autouse=True)
def _no_complex_warning():
    """Refusing must not go through numpy's ComplexWarning (the imaginary part silently dropped)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


@pytest.mark.parametrize("x", COMPLEX_ARRAYS, ids=repr)
def test_real_array_refuses_complex(x) -> None:
    with pytest.raises(ValueError, match="expected flux to be real .*; got .*complex"):
        _validate.real_array(x, "flux")


def test_real_array_still_takes_real_input() -> None:
    np.testing.assert_array_equal(_validate.real_array([1, 2.5, "3"], "x"), [1.0, 2.5, 3.0])
    np.testing.assert_array_equal(_validate.real_array(np.array([1, 2], dtype=object), "x"),
                                  [1.0, 2.0])
    assert _validate.real_array(np.float32(2.0), "x").dtype == np.float64
    with pytest.raises(ValueError, match="numeric array-like"):
        _validate.real_array([[1.0], [1.0, 2.0]], "x")
    with pytest.raises(ValueError, match="numeric array-like"):
        _validate.real_array(["a"], "x")


@pytest.mark.parametrize("x", COMPLEX_SCALARS, ids=repr)
def test_scalar_converters_refuse_complex(x) -> None:
    with pytest.raises(ValueError, match="expected t0 to be real .*; got complex"):
        _validate.finite_scalar(x, "t0")
    with pytest.raises(ValueError, match="expected period to be real .*; got complex"):
        _validate.positive_scalar(x, "period")
    with pytest.raises(ValueError, match="expected L to be a non-negative integer; got complex"):
        _validate.degree(x)
    with pytest.raises(ValueError, match="expected beta to be real"):
        _validate.latitude_of_sub_observer(x)


def test_times_refuses_complex() -> None:
    with pytest.raises(ValueError, match="expected times to be real"):
        _validate.times(np.arange(3) + 0j)


def test_containers_refuse_complex() -> None:
    t = np.arange(8.0)
    with pytest.raises(ValueError, match="expected astrometry x to be real"):
        bm.AstrometricData(t, np.zeros(8) + 0j, np.zeros(8), 0.1)
    with pytest.raises(ValueError, match="expected astrometry sigma_y to be real"):
        bm.AstrometricData(t, np.zeros(8), np.zeros(8), 0.1, sigma_y=0.1 + 0j)
    with pytest.raises(ValueError, match="expected photometry flux to be real"):
        bm.PhotometricData(t, np.ones(8, dtype=complex), 0.01)
    with pytest.raises(ValueError, match="expected photometry times to be real"):
        bm.PhotometricData(t.astype(complex), np.ones(8), 0.01)
    with pytest.raises(ValueError, match="expected scan projection to be real"):
        bm.Channel.create("scan", t, np.zeros(8), 0.1, np.array([0.5, 0.5, 0.0], dtype=complex))


def test_model_refuses_complex_period() -> None:
    d = bm.PhotometricData(np.linspace(0, 1, 20), np.ones(20), 0.01)
    with pytest.raises(ValueError, match="expected period to be real"):
        bm.SurfaceModel(3, period=np.complex128(1.0), photometry=d)
