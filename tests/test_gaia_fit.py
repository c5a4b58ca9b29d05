"""A DR4-format EPOCH_ASTROMETRY file through read_gaia_epoch_astrometry, `bayesmap fit --gaia`
and the report."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from test_gaia import NS_DAY, TCB_J2017_5, write_csv, write_ecsv

import bayesmap as bm
from bayesmap.cli import commands as cli
from bayesmap.data import files

L, THETA, PERIOD = 4, 0.3, 3.1
TRUTH = {"ra_offset": 0.4, "dec_offset": -0.2, "parallax": 35.0, "pmra": 120.0, "pmdec": -80.0}


def _transits(rng: np.random.Generator) -> tuple[list[tuple], bm.AlongScanData]:
    """One row per field-of-view transit, 3 CCDs each, with NaN, an unused CCD and an empty
    transit."""
    t, psi, fpar = bm.gaia_scan_law(n_pairs=30, rng=rng)
    ccd_t = (t[:, None] + np.arange(3)[None, :] * 4.4 / 86400.0).ravel()
    data = bm.observe_along_scan(bm.spot(L, 0.3, 0.5, 0.2), -0.5, ccd_t, np.repeat(psi, 3),
                                 position_angle=2.0, angular_radius=THETA, sigma=5e-3,
                                 parallax_factor=np.repeat(fpar, 3), period=PERIOD,
                                 astrometric=TRUTH, rng=rng)
    rows: list[tuple] = []
    for k in range(t.size):
        sl = slice(3 * k, 3 * k + 3)
        tcb = [TCB_J2017_5 + round(float(v) * NS_DAY) for v in data.times[sl]]
        pos = [float(v) for v in data.w[sl]]
        err = [float(v) for v in data.sigma[sl]]
        used = [True, True, True]
        if k == 3:
            pos[1] = math.nan  # a missing centroid
        if k == 5:
            used[2] = False  # rejected by AGIS
        rows.append((5853498713190525696, tcb, pos, err, [math.degrees(psi[k])] * 3, used, used,
                     float(fpar[k]), 0))
        if k == 7:
            # a wholly empty transit
            rows.append((5853498713190525696, [], [], [], [], [], [], 0.0, 0))
    return rows, data


@pytest.mark.parametrize("writer", [write_csv, write_ecsv], ids=["csv", "ecsv"])
def test_a_dr4_file_goes_through_the_reader_the_fit_and_the_report(tmp_path: Path, writer) -> None:
    rows, data = _transits(np.random.default_rng(7))
    path = writer(tmp_path / ("epoch." + ("csv" if writer is write_csv else "ecsv")), rows)
    read = bm.read_gaia_epoch_astrometry(path)
    assert len(read) == len(data) - 2  # the NaN centroid and the rejected CCD are dropped
    keep = np.ones(len(data), dtype=bool)
    keep[[3 * 3 + 1, 3 * 5 + 2]] = False
    np.testing.assert_allclose(read.w, data.w[keep], rtol=1e-15)
    np.testing.assert_allclose(read.times, data.times[keep], atol=2e-9)  # ns rounding
    np.testing.assert_allclose(read.scan_angle, data.scan_angle[keep], atol=1e-14)
    out = tmp_path / "fit"
    code = cli.main(["fit", "--gaia", str(path), "--L", str(L), "--period", str(PERIOD),
                     "--angular-radius", str(THETA), "--out", str(out), "--nwalkers", "16",
                     "--nsteps", "60"])
    assert code == 0
    res, _ = bm.load(out / "posterior.nc")
    assert res.model.sky and res.model.nuisances.names == ("ra_offset", "dec_offset", "parallax",
                                                           "pmra", "pmdec")
    assert {"position_angle", "beta"} <= set(res.free)
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "position angle Ω" in html and "Sky orientation" in html and "Linear nuisances" in html
    assert ("Along-scan residuals" in html and (out / "sky.png").is_file()
            and (out / "along_scan.png").is_file())
    post = res.model.nuisance_posterior(-0.5, 1e2, 1.0, 2.0, 2.0)
    z = (post.mean - np.array([TRUTH[n] for n in post.names])) / post.std
    assert np.all(np.abs(z) < 5), z


def test_gaia_options_are_checked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows, _ = _transits(np.random.default_rng(8))
    path = write_csv(tmp_path / "epoch.csv", rows)
    base = ["fit", "--gaia", str(path), "--L", "3", "--period", "3", "--out", str(tmp_path / "o")]
    assert cli.main(base) == 2
    assert ("expected --angular-radius (mas), or --prior angular_radius=..., with --gaia"
            in capsys.readouterr().err)
    assert cli.main([*base, "--angular-radius", "0.3", "--along-scan", str(path)]) == 2
    assert "not both" in capsys.readouterr().err
    assert cli.main([*base[:1], "--photometry", str(path), *base[3:], "--source-id", "1"]) == 2
    assert "--source-id only with --gaia" in capsys.readouterr().err
    # a prior on θ★ alone is enough: its centre is the nominal value
    assert cli.main([*base, "--prior", "angular_radius=normal:0.3,0.03", "--nwalkers", "16",
                     "--nsteps", "20"]) == 0


def test_along_scan_csv_round_trip(tmp_path: Path) -> None:
    _, data = _transits(np.random.default_rng(9))
    back = files.read_along_scan(files.write_along_scan(tmp_path / "w.csv", data))
    for name in ("times", "w", "sigma", "scan_angle", "parallax_factor"):
        np.testing.assert_array_equal(getattr(back, name), getattr(data, name))
