"""Sky orientation: celestial and along-scan design matrices against a brute-force oracle."""

from __future__ import annotations

import numpy as np
import pytest
from _oracles import oracle_design

import bayesmap as bm

L, PERIOD, T0 = 5, 1.37, 0.41
TIMES = np.sort(np.random.default_rng(11).uniform(-2.0, 5.0, 9))
PSI = np.random.default_rng(12).uniform(-np.pi, np.pi, TIMES.size)


def _sky_oracle(beta: float, omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the visible hemisphere (X, Y moments), then rotate onto the sky (CONVENTIONS.md)."""
    o = oracle_design(L, beta, TIMES, PERIOD, T0)
    east = -o["x"] * np.cos(omega) + o["y"] * np.sin(omega)
    north = o["x"] * np.sin(omega) + o["y"] * np.cos(omega)
    w = east * np.sin(PSI)[:, None] + north * np.cos(PSI)[:, None]  # w = Δα* sin ψ + Δδ cos ψ
    return east, north, w


@pytest.mark.parametrize("beta", [-0.7, 0.0, 0.5, np.pi / 2, -np.pi / 2])
@pytest.mark.parametrize("omega", [0.0, 1.0, 2.5, 5.5])
def test_celestial_and_along_scan_match_the_oracle(beta: float, omega: float) -> None:
    east, north, w = _sky_oracle(beta, omega)
    cel = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="celestial", position_angle=omega)
    scale = np.max(np.abs(np.concatenate([east, north])))
    np.testing.assert_allclose(cel, np.concatenate([east, north]), rtol=0, atol=1e-10 * scale)
    al = bm.design_matrix(L, beta, TIMES, PERIOD, T0, kind="along_scan", position_angle=omega, scan_angle=PSI)
    np.testing.assert_allclose(al, w, rtol=0, atol=1e-10 * scale)


def test_position_angle_zero_puts_y_north_and_x_west() -> None:
    A = bm.design_matrix(L, 0.4, TIMES, PERIOD, T0)
    cel = bm.design_matrix(L, 0.4, TIMES, PERIOD, T0, kind="celestial", position_angle=0.0)
    n = TIMES.size
    np.testing.assert_allclose(cel[n:], A[n:], atol=1e-15)  # Δδ = Y
    np.testing.assert_allclose(cel[:n], -A[:n], atol=1e-15)  # Δα* = -X: +X points west
    # a scan along north (ψ = 0) measures Δδ; along east (ψ = π/2) measures Δα*
    np.testing.assert_allclose(bm.design_matrix(L, 0.4, TIMES, PERIOD, T0, kind="along_scan",
                                                position_angle=0.7, scan_angle=np.zeros(n)),
                               bm.design_matrix(L, 0.4, TIMES, PERIOD, T0, kind="celestial",
                                                position_angle=0.7)[n:], atol=1e-15)


def test_sky_kinds_vectorise_over_beta() -> None:
    betas = np.array([-0.3, 0.2, 1.0])
    many = bm.design_matrix(L, betas, TIMES, kind="along_scan", position_angle=3.0, scan_angle=PSI)
    for k, b in enumerate(betas):
        np.testing.assert_array_equal(many[k], bm.design_matrix(L, b, TIMES, kind="along_scan", position_angle=3.0,
                                                                scan_angle=PSI))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"kind": "celestial", "position_angle": 7.0}, r"position_angle in \[0, 2π\)"),
    ({"kind": "celestial", "position_angle": -0.1}, r"position_angle in \[0, 2π\)"),
    ({"kind": "celestial", "position_angle": np.nan}, "finite"),
    ({"kind": "along_scan"}, "expected scan_angle of shape"),
    ({"kind": "along_scan", "scan_angle": np.zeros(3)}, r"scan_angle of shape \(9,\)"),
    ({"kind": "along_scan", "scan_angle": np.full(9, 7.0)}, r"scan_angle in \[-2π, 2π\)"),
    ({"kind": "celestial", "scan_angle": np.zeros(9)}, "no scan_angle"),
])
def test_sky_kinds_refuse_bad_angles(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        bm.design_matrix(L, 0.3, TIMES, **kwargs)
