"""The manifest of a ``bayesmap campaign fit``: one row per star, read into campaign tasks.

A CSV or ECSV table with the columns

* data paths (relative paths are taken from the manifest's folder), at least one per row:
  ``astrometry`` (2-D astrometry CSV), ``photometry`` (CSV), ``along_scan`` (CSV/ECSV) or
  ``gaia`` (DR4 EPOCH_ASTROMETRY);
* ``period`` (required) and optionally ``L``, ``t0``, ``angular_radius`` (mas for
  along-scan data; for 2-D astrometry the unit of its file), ``mean_variance``,
  ``source_id`` (an integer, for a Gaia file with several sources), ``planets`` (how many
  Keplerian orbits to fit with the surface, :mod:`bayesmap.model.orbits`), with
  ``stellar_mass`` and ``stellar_mass_sd`` (the host's mass prior, M☉, for the planets'
  masses; default 1 and 0.1) and ``thiele_innes_sd`` (mas; default 10);
* optionally ``noise_scale`` and ``excess_noise`` (:mod:`bayesmap.model.noise`): ``true``
  (every channel kind of the star), ``false`` or empty (σ exact), or channel kinds
  separated by spaces or semicolons (``along_scan``, ``photometry``, ``astrometry``);
* optionally ``id`` (default: ``row<k>``, 1-based), used as the task's folder name.

Every problem is a :class:`ManifestError` naming the manifest, the row and the column,
what was expected and what was there: an unknown or missing column, a value that is
not a number, a data file that does not exist.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bayesmap.campaign.task import Task
from bayesmap.util.types import PathLike

__all__ = ["DATA_COLUMNS", "NOISE_COLUMNS", "NUMBER_COLUMNS", "ManifestError", "read_manifest"]

DATA_COLUMNS = ("astrometry", "photometry", "along_scan", "gaia")
NUMBER_COLUMNS = ("L", "period", "t0", "angular_radius", "mean_variance", "source_id",
                  "planets", "stellar_mass", "stellar_mass_sd", "thiele_innes_sd")
NOISE_COLUMNS = ("noise_scale", "excess_noise")
_KNOWN = ("id", *DATA_COLUMNS, *NUMBER_COLUMNS, *NOISE_COLUMNS)
_KINDS = ("along_scan", "astrometry", "photometry")


class ManifestError(ValueError):
    """A manifest that cannot be turned into tasks; the message says where and what."""


def _rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    if path.suffix.lower() == ".ecsv":
        from astropy.table import Table

        try:
            table = Table.read(path, format="ascii.ecsv")
        except Exception as exc:  # noqa: BLE001 - astropy raises many kinds for a malformed ECSV
            raise ManifestError(f"{path}: expected an ECSV table; cannot read it "
                                f"({type(exc).__name__}: {exc})") from None
        cols = list(table.colnames)
        return cols, [{c: "" if getattr(row[c], "mask", False) is True else str(row[c])
                       for c in cols}
                      for row in table]
    with open(path, encoding="utf-8", newline="") as fh:
        lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    cols = [c.strip() for c in (reader.fieldnames or [])]
    rows: list[dict[str, str]] = []
    for raw in reader:
        if None in raw:
            raise ManifestError(f"{path}, row {len(rows) + 1}: expected {len(cols)} values "
                                f"(the header's columns); got more")
        rows.append({k.strip(): (v or "").strip() for k, v in raw.items()})
    return cols, rows


def _number(path: Path, k: int, col: str, text: str, *, integer: bool = False) -> float | int:
    try:
        v = float(text)
    except ValueError:
        raise ManifestError(f"{path}, row {k}, column {col!r}: expected a number; "
                            f"got {text!r}") from None
    if not math.isfinite(v):
        raise ManifestError(f"{path}, row {k}, column {col!r}: expected a finite number; "
                            f"got {text!r}")
    if integer:
        if v != int(v) or v < 0:
            raise ManifestError(f"{path}, row {k}, column {col!r}: expected a non-negative "
                                f"integer; got {text!r}")
        return int(v)
    return v


def read_manifest(path: PathLike, *, L: int | None = None,
                  sampler: Mapping[str, Any] | None = None) -> list[Task]:
    """The tasks of a manifest; ``L`` is the degree of rows without an ``L`` column value."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(2, "No such file", str(p))
    cols, rows = _rows(p)
    unknown = [c for c in cols if c not in _KNOWN]
    if unknown:
        raise ManifestError(f"{p}: expected columns among {list(_KNOWN)}; got unknown {unknown}")
    if not any(c in cols for c in DATA_COLUMNS):
        raise ManifestError(f"{p}: expected at least one data column among {list(DATA_COLUMNS)}; "
                            f"got columns {cols}")
    if "period" not in cols:
        raise ManifestError(f"{p}: expected a 'period' column (the rotation period of each star); "
                            f"got columns {cols}")
    if "L" not in cols and L is None:
        raise ManifestError(f"{p}: expected an 'L' column or the --L option; got neither")
    if not rows:
        raise ManifestError(f"{p}: expected at least one row; the manifest has none")
    tasks = []
    for k, row in enumerate(rows, start=1):
        data = {}
        for c in DATA_COLUMNS:
            if row.get(c):
                f = Path(row[c]) if Path(row[c]).is_absolute() else p.parent / row[c]
                if not f.is_file():
                    raise ManifestError(f"{p}, row {k}, column {c!r}: expected an existing data "
                                        f"file; {str(f)!r} does not exist")
                data[c] = str(f.resolve())
        if not data:
            raise ManifestError(f"{p}, row {k}: expected a data file in one of "
                                f"{[c for c in DATA_COLUMNS if c in cols]}; got none")
        model: dict[str, Any] = {}
        for c in NUMBER_COLUMNS:
            if row.get(c):
                model[c] = _number(p, k, c, row[c], integer=c in ("L", "source_id", "planets"))
            elif c == "period":
                raise ManifestError(f"{p}, row {k}, column 'period': expected a number; "
                                    "got an empty value")
        bad = [c for c in ("stellar_mass", "stellar_mass_sd", "thiele_innes_sd")
               if c in model and not model[c] > 0]
        if bad:
            raise ManifestError(f"{p}, row {k}, column {bad[0]!r}: expected a positive number "
                                f"(M☉ for masses, mas for thiele_innes_sd); got {row[bad[0]]!r}")
        if model["period"] <= 0 or model.get("angular_radius", 1.0) <= 0:
            raise ManifestError(f"{p}, row {k}: expected a positive period and angular radius; got "
                                f"{row.get('period')!r} and {row.get('angular_radius')!r}")
        model.setdefault("L", L)
        for c in NOISE_COLUMNS:
            value = _noise(p, k, c, row.get(c) or "")
            if value:
                model[c] = value
        tid = row.get("id") or f"row{k}"
        try:
            tasks.append(Task(tid, model, dict(sampler or {}), data=data))
        except ValueError as exc:
            raise ManifestError(f"{p}, row {k}: {exc}") from None
    ids = [t.id for t in tasks]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ManifestError(f"{p}: expected unique ids; repeated: {dup[:5]}")
    return tasks


def _noise(p: Path, k: int, column: str, text: str) -> bool | list[str]:
    """A noise column's value: true/false, or channel kinds by name."""
    word = text.strip().lower()
    if word in ("", "false", "no", "0"):
        return False
    if word in ("true", "yes", "1"):
        return True
    kinds = [w for w in word.replace(";", " ").split() if w]
    unknown = [w for w in kinds if w not in _KINDS]
    if unknown:
        raise ManifestError(f"{p}, row {k}, column {column!r}: expected true, false or channel "
                            f"kinds among {list(_KINDS)}; got {text!r}")
    return kinds
