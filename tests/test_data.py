import warnings

import numpy as np
import pytest

import bayesmap as bm


def test_astrometric_data_accepts_scalar_and_per_epoch_sigma(rng):
    t = np.sort(rng.uniform(0, 1, 10))
    d = bm.AstrometricData(t, rng.normal(size=10), rng.normal(size=10), 0.1)
    assert d.sigma.shape == (10,) and np.all(d.sigma == 0.1)
    s = rng.uniform(0.1, 0.2, 10)
    d2 = bm.AstrometricData(t, np.zeros(10), np.zeros(10), s, sigma_y=2 * s)
    np.testing.assert_array_equal(d2.sigma_y, 2 * s)
    cx, cy = d2.channels()
    np.testing.assert_array_equal(cx.projection[0], [1, 0, 0])
    np.testing.assert_array_equal(cy.projection[0], [0, 1, 0])
    assert len(d2) == 10


def test_mismatched_shapes_name_both_shapes():
    with pytest.raises(ValueError, match=r"x of shape \(5,\) matching times \(N=5\); got \(4,\)"):
        bm.AstrometricData(np.arange(5.0), np.zeros(4), np.zeros(5), 1.0)
    with pytest.raises(ValueError, match="flux of shape"):
        bm.PhotometricData(np.arange(5.0), np.zeros(6), 1.0)


def test_nan_rows_are_named_and_can_be_dropped():
    t = np.arange(6.0)
    x = np.array([0, 1, np.nan, 3, 4, 5.0])
    y = np.array([0, 1, 2, 3, np.inf, 5.0])
    with pytest.raises(ValueError, match=r"2 row\(s\): 2, 4"):
        bm.AstrometricData(t, x, y, 0.1)
    with pytest.warns(UserWarning, match="dropping 2 non-finite row"):
        d = bm.AstrometricData(t, x, y, 0.1, drop_nan=True)
    np.testing.assert_array_equal(d.times, [0, 1, 3, 5])


@pytest.mark.parametrize("sigma", [0.0, -1.0, [1, 1, 0]])
def test_sigma_must_be_positive(sigma):
    with pytest.raises(ValueError, match="sigma > 0"):
        bm.PhotometricData([0.0, 1.0, 2.0], [1.0, 1.0, 1.0], sigma)


def test_empty_ragged_and_non_numeric_input():
    with pytest.raises(ValueError, match="at least one epoch"):
        bm.PhotometricData([], [], 1.0)
    with pytest.raises(ValueError, match="numeric"):
        bm.PhotometricData([0.0, 1.0], ["a", "b"], 1.0)
    with pytest.raises(ValueError, match="numeric"):
        bm.AstrometricData([0.0, 1.0], [[1.0], [1.0, 2.0]], [0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="times of shape"):
        bm.PhotometricData(np.zeros((2, 2)), np.zeros((2, 2)), 1.0)


def test_channel_projection_shapes(rng):
    t = np.arange(4.0)
    c = bm.Channel.create("scan", t, np.zeros(4), 1.0, [0.5, 0.5, 0.0])
    assert c.projection.shape == (4, 3)
    with pytest.raises(ValueError, match=r"projection of shape \(3,\) or \(N, 3\)"):
        bm.Channel.create("scan", t, np.zeros(4), 1.0, np.zeros((4, 2)))


def test_model_warns_when_epochs_cannot_resolve_L():
    d = bm.PhotometricData(np.linspace(0, 1, 8), np.ones(8), 0.01)
    with pytest.warns(bm.AliasingWarning, match="fewer than 2L\\+1 = 11"):
        bm.SurfaceModel(5, photometry=d)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bm.SurfaceModel(3, photometry=d)


def test_model_refuses_missing_or_wrong_data():
    with pytest.raises(ValueError, match="at least one of astrometry"):
        bm.SurfaceModel(3)
    with pytest.raises(TypeError, match="AstrometricData"):
        bm.SurfaceModel(3, astrometry=np.zeros(3))
    d = bm.PhotometricData(np.linspace(0, 1, 20), np.ones(20), 0.01)
    with pytest.raises(ValueError, match="period"):
        bm.SurfaceModel(3, period=0.0, photometry=d)
    with pytest.raises(ValueError, match="non-negative integer"):
        bm.SurfaceModel(-1, photometry=d)
