"""Every Python code block of the documentation runs.

Each page's ```python blocks run in order in one fresh interpreter (they share a
namespace, as a reader pasting them would), from the repository root so that the files they
read exist, with the figures on Agg and their files written to a temporary folder.  A page
whose code needs jax and jaxoplanet is skipped where they are not installed.  The README's
blocks run too.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([*(ROOT / "docs").glob("**/*.md"), ROOT / "README.md"])
PAGES = [p for p in PAGES if "_build" not in p.parts and "generated" not in p.parts]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def _code(page: Path) -> str:
    return "\n".join(BLOCK.findall(page.read_text()))


def test_the_docs_have_code_to_run() -> None:
    assert sum(bool(_code(p)) for p in PAGES) >= 8


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in PAGES if _code(p)],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_a_page_s_code_runs(page: Path, tmp_path: Path) -> None:
    code = _code(page)
    if "jax" in code and importlib.util.find_spec("jaxoplanet") is None:
        pytest.skip("needs jax and jaxoplanet")
    work = tmp_path / "work"
    shutil.copytree(ROOT / "tests" / "data", work / "tests" / "data")  # the files pages read
    script = work / "page.py"
    script.write_text(code)
    env = dict(os.environ, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, str(script)], cwd=work, env=env, capture_output=True,
                          text=True, timeout=600, check=False)
    assert proc.returncode == 0, f"{page.name}:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
