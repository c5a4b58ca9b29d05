"""Smoke tests for the example scripts: each runs with ``--fast`` and writes its figures.

Every script in ``examples/`` is run as a user would run it (``python examples/NAME.py
--fast --out DIR``) in a fresh interpreter; the test checks the exit code and that the
expected PNGs (and the gallery CSV) exist and are non-empty.  The whole file takes well
under three minutes.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

EXPECTED = {
    "a_sensitivity.py": ["sensitivity.png", "sensitivity_lm.png"],
    "b_rank.py": ["rank.png"],
    "c_starspot.py": ["starspot.png", "starspot2.png"],
    "d_decomposition.py": ["decomposition.png"],
    "e_jitter_planner.py": ["jitter_planner.png"],
    "f_reconstruct.py": [f"recon_{case}_{noise}.png" for case in ("small_midlat", "toi3884_like")
                         for noise in ("noiseless", "snr100", "snr10")] + ["recon_overview.png"],
    "g_gallery.py": ["gallery_summary.png", "gallery.csv"],
    "h_gaia_mdwarf.py": ["gaia_mdwarf.png"],
    "i_photocentre_bias.py": ["photocentre_bias.png", "photocentre_bias.csv",
                              "photocentre_bias.md"],
    "j_honest_intervals.py": ["honest_intervals.png", "honest_intervals.csv",
                              "honest_intervals.md"],
    "k_planets_in_jitter.py": ["planets_in_jitter.png", "planets_in_jitter.csv",
                               "planets_in_jitter.md"],
    "l_rv_m_dwarf.py": ["rv_m_dwarf.png", "rv_m_dwarf.csv", "rv_m_dwarf.md"],
}


def test_every_example_is_covered():
    scripts = {p.name for p in EXAMPLES.glob("[a-z]_*.py")}
    assert scripts == set(EXPECTED), (
        f"examples without a smoke test: {sorted(scripts - set(EXPECTED))}")


# the longest: CI's slow set (-m slow)
SLOW = {"f_reconstruct.py", "k_planets_in_jitter.py", "l_rv_m_dwarf.py"}


@pytest.mark.parametrize("script", [pytest.param(s, marks=pytest.mark.slow) if s in SLOW else s
                                    for s in sorted(EXPECTED)])
def test_example_runs_fast(script, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), "--fast",
                           "--out", str(tmp_path)],
                          cwd=EXAMPLES.parent, env=env, capture_output=True, text=True,
                          timeout=300 if script in SLOW else 120, check=False)
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    for name in EXPECTED[script]:
        path = tmp_path / name
        assert path.is_file(), f"{script} did not write {name}; stdout:\n{proc.stdout[-2000:]}"
        assert path.stat().st_size > 0, f"{script} wrote an empty {name}"
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{name} is not a PNG"


def test_honest_intervals_confirmation_runs_fast(tmp_path):
    """``--confirm``: fresh galleries fitted before and after, the paired table per gallery and
    pooled."""
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(EXAMPLES / "j_honest_intervals.py"), "--fast",
                           "--out", str(tmp_path), "--confirm", "3:2,4:1", "--jobs", "1"],
                          cwd=EXAMPLES.parent, env=env, capture_output=True, text=True, timeout=180,
                          check=False)
    assert proc.returncode == 0, f"failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    md = (tmp_path / "honest_intervals_confirm.md").read_text().splitlines()
    assert ([line.split("|")[1].strip() for line in md[2:]]
            == ["seed 3", "seed 4", "pooled (2 galleries)"])
    assert [int(line.split("|")[2]) for line in md[2:]] == [2, 1, 3]
    for seed in (3, 4):
        for name in ("before", "defaults"):
            assert (tmp_path / f"confirm-{seed}" / name / "campaign.json").is_file()
