r"""Reading Gaia DR4 epoch astrometry: the archive's EPOCH_ASTROMETRY product.

Formats
-------
CSV (``.csv``), ECSV (``.ecsv``), VOTable (``.vot``, ``.votable``, ``.xml``) and FITS
(``.fits``, ``.fit``, ``.fits.gz``, ``.fit.gz``), chosen by the file's suffix and read
through :class:`astropy.table.Table`.

Columns (``shared/CONVENTIONS.md``, "Gaia DR4 epoch astrometry")
-----------------------------------------------------------------
Each row is one field-of-view transit of one source.  Per CCD (an array per row):

* ``centroid_pos_al`` (mas) and ``centroid_pos_error_al`` (mas): the along-scan
  abscissa w and its standard error;
* ``scan_pos_angle`` (deg): ψ, from celestial north through east;
* ``obs_time_tcb`` (ns from J2010.0 = 2010-01-01T00:00 TCB);
* ``used_by_agis_al``: whether the value entered Gaia's astrometric solution.

Per transit (a scalar per row): ``source_id``, ``parallax_factor_al`` (f_ϖ) and
``obs_time_bary_corr`` (ns, added to the time).  Column names are matched without
regard to case; other columns are ignored.  A column that carries a unit (ECSV,
VOTable, FITS) is converted from it (a unit that astropy does not know is taken to be the
one above, with a warning); a column without one (CSV) is taken to be in the unit above.

Scan angles in radians without a unit
-------------------------------------
A ``scan_pos_angle`` column without a unit (or with one astropy does not know) is taken
to be in degrees, but it is refused (:class:`~bayesmap.data.files.DataFileError`) as
radians when its used values come from at least 8 transits
(:data:`RADIANS_MIN_TRANSITS`), all lie within ±2π and spread over at least 1 (max − min
>= :data:`RADIANS_MIN_SPREAD`).  Read as degrees such values would put every transit's scan
within a 12.6° window while still differing by a degree or more, which Gaia's scanning law
does not do: the scan direction over a source precesses with a period of ~63 d, so a
source's transits, taken in groups over the mission, span tens to hundreds of degrees
(the gaiasupdate sample: −166.7° to 178.3° over its 77 transits with used values).  In
radians the real angles all lie in [−π, 2π] and spread over radians.  A few transits from
one visit (angles within a fraction of a degree) or a narrow spread can be either unit and
are read as degrees.  A column with a unit (``rad`` included) is converted and never
refused on these grounds.

Truncated and ragged text rows
------------------------------
astropy silently drops a CSV row cut inside a quoted array (and everything after it) and
fills a CSV row with too few fields with masked cells, which would read as missing values.
So CSV and ECSV files are also parsed record by record with :mod:`csv` (quotes honoured,
ECSV comment lines skipped): a record cut short (the file ends inside a quoted field), a
record with more or fewer fields than the header, or a number of records other than the
table's rows raises :class:`~bayesmap.data.files.DataFileError` naming the line (1-based,
as editors count) and the table row.  A file whose last line has no line break is read,
with a warning: cut there, its last value could be incomplete without any other sign.
VOTable and FITS files are left to astropy.

Quirks of the archive's files that are handled
-----------------------------------------------
* CSV writes arrays as ``"(a, b, …)"`` strings and ECSV as ``"[a,b,…]"`` strings;
  either may hold ``NaN`` (or ``null``) and wholly empty transits (``()``, ``[]``, an
  empty cell, or all-NaN arrays).
* The CSV header can repeat the name ``used_by_agis_al``, the second column being
  really ``used_by_agis_ac``.  astropy renames the repeat (``used_by_agis_al_1``); the
  *first* column of that name is the along-scan flag.
* VOTable gives masked arrays, integer ones included (a masked integer is treated as
  missing, never as its fill value; a masked flag as false).
* FITS may store the flags as the bytes ``'T'`` and ``'F'`` (84 and 70).

Output
------
One :class:`~bayesmap.data.channels.AlongScanData` with one row per CCD value whose
``used_by_agis_al`` is true and whose position, error, scan angle and time are finite,
sorted by time (stably):

.. math:: t = \frac{t_\mathrm{TCB} + \Delta t_\mathrm{bary}}{86400\times10^9\ \mathrm{ns/d}}
          - 2739.375\ \mathrm{d},

days from J2017.5 TCB (J2017.5 − J2010.0 = 7.5 × 365.25 d), the DR4 reference epoch
(so ``reference_epoch = 0``); w and sigma in mas; ψ in radians; each value's parallax
factor is that of its transit.  The times are computed in float64, good to ~1e-12 d.

Errors
------
Every problem with the file raises :class:`bayesmap.data.files.DataFileError` (a
``ValueError``) naming the file and, where there is one, the column; rows are table rows
counted from 0, CCDs within a transit from 0.
"""

from __future__ import annotations

import csv
import io
import numbers
import os
import re
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bayesmap.data.channels import (
    AlongScanData,
    sigma_problem,
    significance_message,
    significance_problem,
)
from bayesmap.data.files import DataFileError
from bayesmap.util.types import FloatArray, PathLike

__all__ = ["J2017_5_DAYS_AFTER_J2010", "read_gaia_epoch_astrometry"]

#: J2017.5 (the Gaia DR4 reference epoch) − J2010.0 (the origin of ``obs_time_tcb``), in days.
J2017_5_DAYS_AFTER_J2010 = 7.5 * 365.25
NS_PER_DAY = 86400e9

_FORMATS = {
    ".csv": "ascii.csv",
    ".ecsv": "ascii.ecsv",
    ".vot": "votable",
    ".votable": "votable",
    ".xml": "votable",
    ".fits": "fits",
    ".fit": "fits",
    ".fits.gz": "fits",
    ".fit.gz": "fits",
}

#: Per-CCD array columns and the unit a column without one is in.
CCD_COLUMNS = {
    "centroid_pos_al": "mas",
    "centroid_pos_error_al": "mas",
    "scan_pos_angle": "deg",
    "obs_time_tcb": "ns",
}
FLAG_COLUMN = "used_by_agis_al"
#: Per-transit scalar columns and their units (``None``: dimensionless).
TRANSIT_COLUMNS: dict[str, str | None] = {"parallax_factor_al": None, "obs_time_bary_corr": "ns"}
REQUIRED_COLUMNS = ("source_id", *CCD_COLUMNS, FLAG_COLUMN, *TRANSIT_COLUMNS)
#: Scan angles without a unit are refused as radians (module docstring) when the used
#: values span at least this many transits, all |ψ| <= 2π and max − min >= this spread.
RADIANS_MIN_TRANSITS = 8
RADIANS_MIN_SPREAD = 1.0

_TEXT_FORMATS = ("ascii.csv", "ascii.ecsv")

_MISSING = frozenset({"", "nan", "null", "none", "--", "masked"})
_TRUE = frozenset({"true", "t", "1"})
_FALSE = frozenset({"false", "f", "0"}) | _MISSING
_FITS_TRUE, _FITS_FALSE = 84, 70  # ord("T"), ord("F")


def read_gaia_epoch_astrometry(
    path: PathLike, *, source_id: int | np.integer[Any] | None = None
) -> AlongScanData:
    r"""Read a Gaia DR4 EPOCH_ASTROMETRY file into along-scan data.

    Parameters
    ----------
    path : str or os.PathLike
        A CSV, ECSV, VOTable or FITS file from the Gaia archive (see the module
        docstring for the suffixes, columns and quirks handled).
    source_id : int, optional
        The source to read (a Python or numpy integer); needed when the file holds more
        than one.

    Returns
    -------
    AlongScanData
        One row per CCD value with ``used_by_agis_al`` true and finite position, error,
        scan angle and time, sorted by time: ``times`` in days from J2017.5 TCB
        (barycentric correction added), ``w`` and ``sigma`` in mas, ``scan_angle`` in
        radians, ``parallax_factor`` per value (its transit's), ``reference_epoch`` 0.

        .. math:: t = (t_\mathrm{TCB} + \Delta t_\mathrm{bary}) / 86400\times10^9 - 2739.375.

    Raises
    ------
    DataFileError
        (a ``ValueError``; the message names the file) An unknown suffix; a file astropy
        cannot read in that format; a missing column; a cell that is not a number (or,
        for ``used_by_agis_al``, a flag); per-CCD arrays of different lengths in one
        transit; a non-integer ``source_id`` column; several sources and no
        ``source_id``; a ``source_id`` not in the file (the message lists those that
        are); no usable CCD value; an error <= 0 or outside [1e-12, 1e100] mas, a scan
        angle outside [-360, 360) deg or a ``|w| / sigma`` above 1e100 on a used value
        (row and CCD named); a column whose unit does not convert to the one expected; a
        ``scan_pos_angle`` column without a unit whose values only radians explain; a CSV or
        ECSV row cut short or with more or fewer fields than the header (line named; module
        docstring).
    TypeError
        ``source_id`` that is not an integer.
    FileNotFoundError
        No such file.

    Warns
    -----
    UserWarning
        Used CCD values dropped because their transit's parallax factor is missing; a
        column unit that astropy does not know (the documented unit is assumed); a CSV or
        ECSV file whose last line has no line break.
    """
    p = os.fspath(path)
    is_integer = isinstance(source_id, numbers.Integral) and not isinstance(source_id, bool)
    if source_id is not None and not is_integer:
        raise TypeError(
            "expected source_id to be an integer (a Gaia source_id) or None; got "
            f"{type(source_id).__name__} {source_id!r}"
        )
    table = _read_table(p)
    cols = _find_columns(p, table)
    rows, sid = _select_source(p, table[cols["source_id"]], source_id)

    flat, flag, row_of, ccd_of = _ccd_values(p, table, cols, rows)
    times = flat["obs_time_tcb"] / NS_PER_DAY - J2017_5_DAYS_AFTER_J2010
    plx = flat["parallax_factor_al"]
    w = flat["centroid_pos_al"]
    sigma = flat["centroid_pos_error_al"]
    psi_deg = flat["scan_pos_angle"]
    keep = flag & np.isfinite(w) & np.isfinite(sigma) & np.isfinite(psi_deg) & np.isfinite(times)
    if not keep.any():
        if not flag.any():
            why = "none has used_by_agis_al true"
        else:
            why = (
                f"{int(flag.sum())} with used_by_agis_al true, none with a finite position, "
                "error, scan angle and time"
            )
        raise DataFileError(
            p, None, None,
            f"no usable CCD value for source_id {sid}: {len(rows)} transit(s), "
            f"{flag.size} CCD value(s), {why}",
        )
    missing = flag & ~keep  # used by AGIS, yet NaN/empty here: said, not dropped silently
    if missing.any():
        bad_rows = np.unique(row_of[missing])
        warnings.warn(f"{p}: dropping {int(missing.sum())} CCD value(s) with used_by_agis_al true "
                      "whose position, error, scan angle or time is missing or not finite "
                      f"(table rows {', '.join(map(str, bad_rows[:10]))}"
                      f"{' ...' if bad_rows.size > 10 else ''})", UserWarning, stacklevel=2)
    no_plx = keep & ~np.isfinite(plx)
    if no_plx.any():
        if no_plx.sum() == keep.sum():
            raise DataFileError(
                p, None, "parallax_factor_al",
                f"no usable CCD value for source_id {sid}: every "
                "used value's transit lacks its parallax factor",
            )
        bad_rows = np.unique(row_of[no_plx])
        warnings.warn(f"{p}: dropping {int(no_plx.sum())} used CCD value(s) whose transit has no "
                      f"parallax_factor_al (table rows {', '.join(map(str, bad_rows[:10]))}"
                      f"{' ...' if bad_rows.size > 10 else ''})", UserWarning, stacklevel=2)
        keep &= ~no_plx
    if not _has_unit(table[cols["scan_pos_angle"]]):
        _check_not_radians(p, cols["scan_pos_angle"], sid, psi_deg[keep], row_of[keep])
    _check_values(p, w[keep], sigma[keep], psi_deg[keep], row_of[keep], ccd_of[keep])

    order = np.flatnonzero(keep)[np.argsort(times[keep], kind="stable")]
    return AlongScanData(
        times[order], w[order], sigma[order], np.radians(psi_deg[order]), plx[order], 0.0,
        unit="mas",
    )


def _ccd_values(p: str, table: Any, cols: dict[str, str], rows: NDArray[np.int64]) -> tuple[
        dict[str, FloatArray], NDArray[np.bool_], NDArray[np.int64], NDArray[np.int64]]:
    """Every CCD value of ``rows``, flattened: the per-CCD columns in their units (with the
    barycentric correction added to ``obs_time_tcb``) and each transit's parallax factor;
    the ``used_by_agis_al`` flags; and the table row and CCD index of each value."""
    ccd: dict[str, list[FloatArray]] = {}
    for name, unit in CCD_COLUMNS.items():
        col = table[cols[name]]
        scale = _unit_scale(p, name, col, unit)
        ccd[name] = [_float_cell(p, name, int(i), col[i]) * scale for i in rows]
    flag_col = table[cols[FLAG_COLUMN]]
    used = [_flag_cell(p, cols[FLAG_COLUMN], int(i), flag_col[i]) for i in rows]
    for k, i in enumerate(rows):
        sizes = {name: ccd[name][k].size for name in CCD_COLUMNS} | {FLAG_COLUMN: used[k].size}
        if len(set(sizes.values())) > 1:
            got = ", ".join(f"{n} {s}" for n, s in sizes.items())
            raise DataFileError(
                p, None, None, f"expected per-CCD arrays of one length in table row {i}; got {got}"
            )
    counts = np.array([u.size for u in used], dtype=np.int64)
    flat = {name: np.concatenate(ccd[name]) for name in CCD_COLUMNS}
    for name, scalar_unit in TRANSIT_COLUMNS.items():
        col = table[cols[name]]
        values = _scalar_column(p, name, col, rows) * _unit_scale(p, name, col, scalar_unit)
        flat[name] = np.repeat(values, counts)
    flat["obs_time_tcb"] = flat["obs_time_tcb"] + flat.pop("obs_time_bary_corr")
    ccd_of = np.concatenate([np.arange(n, dtype=np.int64) for n in counts])
    return flat, np.concatenate(used), np.repeat(rows, counts), ccd_of


def _read_table(p: str) -> Any:
    lower = p.lower()
    fmt = next((f for suffix, f in sorted(_FORMATS.items(), key=lambda kv: -len(kv[0]))
                if lower.endswith(suffix)), None)
    if fmt is None:
        raise DataFileError(
            p, None, None,
            "unknown format: expected a Gaia epoch astrometry file with suffix "
            f"{', '.join(_FORMATS)}",
        )
    if not os.path.isfile(p):
        raise FileNotFoundError(f"no such file: {p}")
    from astropy.table import Table

    kwargs: dict[str, Any] = {"use_names_over_ids": True} if fmt == "votable" else {}
    try:
        table = Table.read(p, format=fmt, **kwargs)
    except (ValueError, TypeError, KeyError, IndexError, OSError) as exc:  # astropy's parse errors
        if fmt in _TEXT_FORMATS:
            _check_text_rows(p, fmt, None)  # a cut-short or ragged row, named by its line
        raise DataFileError(p, None, None, f"cannot read as {fmt}: {exc}") from None
    if fmt in _TEXT_FORMATS:
        _check_text_rows(p, fmt, len(table))
    return table


def _check_text_rows(p: str, fmt: str, n_table: int | None) -> None:
    """Parse a CSV or ECSV file's records independently of astropy, which silently drops a
    row cut inside a quoted field and fills a short CSV row with masked values: a record
    cut short (the file ends inside a quoted field), one with more or fewer fields than the
    header, or a count of records other than astropy's table rows (``n_table``) is refused,
    naming its line.  A last line without a line break is warned about."""
    with open(p, "rb") as fh:
        text = fh.read().decode("utf-8", errors="replace").removeprefix("\ufeff")
    lines = io.StringIO(text, newline="").readlines()
    delimiter = ","
    if fmt == "ascii.ecsv":
        if not text.startswith("# %ECSV"):
            return  # not ECSV at all: astropy's message says so
        delimiter = " "
        for line in lines:
            m = re.fullmatch(r"#\s*delimiter:\s*(['\"]?)(.)\1\s*", line.rstrip("\r\n"))
            if m:
                delimiter = m.group(2)
        # comment lines become blank ones (keeping the line count); a space-delimited
        # line loses trailing blanks (which would read as an empty last field)
        lines = ["\n" if line.startswith("#") else
                 line.rstrip(" \t\r\n") + "\n" if delimiter == " " else line
                 for line in lines]
    reader = csv.reader(lines, delimiter=delimiter, quotechar='"', strict=True,
                        skipinitialspace=delimiter == " ")
    header: tuple[int, int] | None = None  # (line, fields)
    rows: list[int] = []  # the line each data record starts on
    end = 0
    while True:
        start = end + 1
        try:
            record = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            where = (f"table row {len(rows)}, starting at line {start}" if header is not None
                     else f"the header, starting at line {start}")
            raise DataFileError(
                p, start, None,
                f"{where}, is cut short ({exc}: the file ends inside a quoted field); is the "
                "file truncated? Download it again",
            ) from None
        end = reader.line_num
        if not record or (len(record) == 1 and not record[0].strip()):
            continue  # a blank line
        if header is None:
            header = (start, len(record))
            continue
        if len(record) != header[1]:
            short = "fewer" if len(record) < header[1] else "more"
            hint = "; is the file truncated?" if short == "fewer" else ""
            raise DataFileError(
                p, start, None,
                f"expected {header[1]} fields in table row {len(rows)}, as in the header "
                f"(line {header[0]}); got {len(record)}, {short} than the header{hint}",
            )
        rows.append(start)
    if n_table is not None and len(rows) != n_table:
        raise DataFileError(
            p, None, None,
            f"astropy read {n_table} table row(s), but the file has {len(rows)} data "
            f"record(s){f' (lines {rows[0]}-{rows[-1]})' if rows else ''}",
        )
    if rows and not text.endswith(("\n", "\r")):
        warnings.warn(
            f"{p}: the last line ({end}, table row {len(rows) - 1}) has no line break; if "
            "the file was cut short, its last value may be incomplete",
            UserWarning, stacklevel=4,
        )


def _find_columns(p: str, table: Any) -> dict[str, str]:
    """Required name -> the table's column name (case-insensitive, first of repeated names)."""
    lower: dict[str, str] = {}
    for name in table.colnames:
        lower.setdefault(name.lower(), name)
    if FLAG_COLUMN not in lower:  # both copies of the repeated CSV name renamed: the first is AL
        renamed = [n for n in table.colnames if re.fullmatch(rf"{FLAG_COLUMN}[._]?\d+", n.lower())]
        if renamed:
            lower[FLAG_COLUMN] = renamed[0]
    missing = [name for name in REQUIRED_COLUMNS if name not in lower]
    if missing:
        raise DataFileError(
            p, None, missing[0],
            f"missing column {missing[0]!r}; expected the EPOCH_ASTROMETRY columns "
            f"{', '.join(REQUIRED_COLUMNS)}; got {', '.join(table.colnames)}",
        )
    if len(table) == 0:
        raise DataFileError(p, None, None, "no transits: the table has no rows")
    return {name: lower[name] for name in REQUIRED_COLUMNS}


def _select_source(
    p: str, col: Any, source_id: int | np.integer[Any] | None
) -> tuple[NDArray[np.int64], int]:
    """Indices of the rows of one source, and its id."""
    kind = col.dtype.kind
    if kind in "iu":
        ids = [None if v is np.ma.masked else int(v) for v in col]
    elif kind in "USO":
        try:
            ids = []
            for v in col:
                text = "" if v is np.ma.masked else str(v).strip()
                ids.append(int(text) if text else None)
        except ValueError:
            raise DataFileError(
                p, None, "source_id", f"expected integer source ids; got {col[0]!r} ..."
            ) from None
    else:
        raise DataFileError(
            p, None, "source_id",
            f"expected an integer source_id column; got dtype {col.dtype} "
            "(64-bit source ids lose digits as floats)",
        )
    if None in ids:
        raise DataFileError(p, None, "source_id", f"expected a source_id in every row; table row "
                            f"{ids.index(None)} has none")
    arr = np.asarray(ids, dtype=np.int64)
    present = list(dict.fromkeys(arr.tolist()))
    shown = ", ".join(map(str, present[:20])) + (" ..." if len(present) > 20 else "")
    if source_id is None:
        if len(present) > 1:
            raise DataFileError(
                p, None, "source_id",
                f"the file holds {len(present)} sources ({shown}); pass "
                "source_id= (--source-id on the command line) to choose one",
            )
        return np.arange(arr.size), int(present[0])
    rows = np.flatnonzero(arr == int(source_id))
    if rows.size == 0:
        raise DataFileError(
            p, None, "source_id",
            f"no rows with source_id {int(source_id)}; the file holds source_id {shown}",
        )
    return rows, int(source_id)


def _unit_scale(p: str, name: str, col: Any, unit: str | None) -> float:
    """Factor from the column's own unit (if it has a recognised one) to ``unit``."""
    from astropy import units as u

    own = getattr(col, "unit", None)
    if isinstance(own, u.UnrecognizedUnit):  # e.g. 'uas', which the FITS unit standard lacks
        own = u.Unit(str(own), parse_strict="silent")
    if own is None:
        return 1.0
    if isinstance(own, u.UnrecognizedUnit):
        warnings.warn(
            f"{p}: column {name!r} has unit {str(own)!r}, which astropy does not know; "
            f"taking it to be in {unit or 'dimensionless'} units",
            UserWarning,
            stacklevel=4,  # the caller of read_gaia_epoch_astrometry
        )
        return 1.0
    try:
        return float(own.to(u.dimensionless_unscaled if unit is None else u.Unit(unit)))
    except u.UnitConversionError:
        raise DataFileError(
            p, None, name, f"expected a unit convertible to {unit or 'dimensionless'}; got {own}"
        ) from None


def _has_unit(col: Any) -> bool:
    """Whether the column states a unit astropy knows (else the documented one is assumed)."""
    from astropy import units as u

    own = getattr(col, "unit", None)
    if isinstance(own, u.UnrecognizedUnit):
        own = u.Unit(str(own), parse_strict="silent")
    return own is not None and not isinstance(own, u.UnrecognizedUnit)


def _check_not_radians(
    p: str, name: str, sid: int, psi: FloatArray, rows: NDArray[np.int64]
) -> None:
    """Refuse scan angles without a unit that only radians explain (module docstring)."""
    transits = np.unique(rows).size
    if transits < RADIANS_MIN_TRANSITS or psi.size == 0:
        return
    lo, hi = float(psi.min()), float(psi.max())
    if max(-lo, hi) <= 2 * np.pi and hi - lo >= RADIANS_MIN_SPREAD:
        raise DataFileError(
            p, None, name,
            f"the column has no unit, so it is taken to be in degrees, but all {psi.size} used "
            f"values of source_id {sid} ({transits} transits) lie in [{lo:.6g}, {hi:.6g}]: "
            f"within +-2 pi yet spread over {hi - lo:.3g}, which only radians explain "
            "(in degrees a source's scan angles span tens to hundreds of degrees over its "
            "transits). State the unit: in ECSV add 'unit: rad' to the column's header entry, "
            "in VOTable or FITS give the column the unit 'rad' (FITS: TUNITn = 'rad'); or "
            "convert the column to degrees (CSV has no units)",
        )


def _tokens(text: str) -> list[str] | None:
    """The items of a "(a, b, …)", "[a,b,…]", "a b …" or "TFT…" cell.

    ``None`` if it is none of them.
    """
    s = text.strip()
    if s[:1] in "([":
        if s[-1:] != {"(": ")", "[": "]"}[s[0]]:
            return None
        s = s[1:-1].strip()
    elif s and set(s) <= {"T", "F"}:  # FITS character flags
        return list(s)
    if not s:
        return []
    return [t.strip() for t in s.split(",")] if "," in s else s.split()


def _as_text(cell: Any) -> str | None:
    if isinstance(cell, bytes | np.bytes_):
        return cell.decode("ascii", errors="replace")
    if isinstance(cell, str):
        return str(cell)  # not np.str_, whose repr would show in the messages
    return None


def _float_cell(p: str, name: str, row: int, cell: Any) -> FloatArray:
    """One row's per-CCD values as float64, missing (masked, NaN, null) as NaN."""
    if cell is np.ma.masked:
        return np.zeros(0)
    text = _as_text(cell)
    if text is not None:
        items = _tokens(text)
        try:
            if items is None:
                raise ValueError(text)
            values = [np.nan if t.lower() in _MISSING else float(t) for t in items]
            return np.array(values, dtype=np.float64)
        except ValueError:
            raise DataFileError(
                p, None, name,
                "expected an array of numbers like '(1.5, 2.0, NaN)' in table row "
                f"{row}; got {text!r}",
            ) from None
    try:
        arr = np.ma.asarray(cell).ravel()
        return np.asarray(np.ma.filled(arr.astype(np.float64), np.nan), dtype=np.float64)
    except (TypeError, ValueError):
        raise DataFileError(p, None, name, f"expected an array of numbers in table row {row}; got "
                            f"{cell!r}") from None


def _flag_cell(p: str, name: str, row: int, cell: Any) -> NDArray[np.bool_]:
    """One row's ``used_by_agis_al`` flags.

    Missing counts as false, 84/70 (FITS 'T'/'F') as true/false.
    """
    if cell is np.ma.masked:
        return np.zeros(0, dtype=bool)
    text = _as_text(cell)
    if text is not None:
        items = _tokens(text)
        if items is not None and all(t.lower() in _TRUE | _FALSE for t in items):
            return np.array([t.lower() in _TRUE for t in items], dtype=bool)
        raise DataFileError(
            p, None, name,
            f"expected an array of flags like '(true, false)' in table row {row}; got {text!r}",
        )
    arr = np.ma.asarray(cell).ravel()
    if arr.dtype.kind == "b":
        return np.asarray(np.ma.filled(arr, False), dtype=bool)
    if arr.dtype.kind not in "iuf":
        raise DataFileError(p, None, name, f"expected flags in table row {row}; got {cell!r}")
    vals = np.ma.filled(arr.astype(np.float64), np.nan)
    ok = np.isnan(vals) | np.isin(vals, (0, 1, _FITS_TRUE, _FITS_FALSE))
    if not ok.all():
        raise DataFileError(
            p, None, name,
            "expected flags (true/false, 1/0, or FITS 'T'/'F' = 84/70) in table "
            f"row {row}; got {vals[~ok][0]:g} at CCD {int(np.flatnonzero(~ok)[0])}",
        )
    return np.isin(vals, (1, _FITS_TRUE))


def _scalar_column(p: str, name: str, col: Any, rows: NDArray[np.int64]) -> FloatArray:
    """A per-transit column at ``rows`` as float64, missing as NaN."""
    out = np.empty(rows.size)
    for k, i in enumerate(rows):
        v = _float_cell(p, name, int(i), col[i])
        if v.size > 1:
            raise DataFileError(
                p, None, name, f"expected one value per transit in table row {i}; got {v.size}"
            )
        out[k] = v[0] if v.size else np.nan
    return out


def _check_values(
    p: str, w: FloatArray, sigma: FloatArray, psi_deg: FloatArray, rows: NDArray[np.int64],
    ccds: NDArray[np.int64],
) -> None:
    """Errors, scan angles and significances of the used values, naming the row and CCD."""
    def where(j: int) -> str:
        return f"table row {int(rows[j])}, CCD {int(ccds[j])}"

    problem = sigma_problem(sigma)
    if problem is not None:
        j, expected = problem
        raise DataFileError(
            p, None, "centroid_pos_error_al",
            f"expected {expected} (mas); got {float(sigma[j])!r} at {where(j)}",
        )
    bad = np.flatnonzero((psi_deg < -360.0) | (psi_deg >= 360.0))
    if bad.size:
        j = int(bad[0])
        raise DataFileError(p, None, "scan_pos_angle", f"expected degrees in [-360, 360); got "
                            f"{float(psi_deg[j])!r} at {where(j)}")
    j2 = significance_problem(w, sigma)
    if j2 is not None:
        raise DataFileError(p, None, "centroid_pos_al", significance_message(
            "centroid_pos_al", float(w[j2]), float(sigma[j2]), f" at {where(j2)}"))
