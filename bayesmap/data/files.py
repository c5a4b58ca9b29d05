"""Reading and writing data files: astrometric and photometric time series.

Formats
-------
* **CSV** (any suffix but ``.ecsv``): a header line naming the columns, then one row per
  epoch.  Fields are separated by commas (or by whitespace if the header has no comma).
  Blank lines and lines whose first non-blank character is ``#`` are ignored.  Column
  names are case-insensitive; extra columns are ignored.
* **ECSV** (suffix ``.ecsv``): read and written with astropy (a core dependency)

Columns
-------
* astrometry: ``time, x, y, sigma`` — or ``sigma_x, sigma_y`` instead of ``sigma``;
* photometry: ``time, flux, sigma``.

Units
-----
Astrometry is in stellar radii (first moments, ``shared/CONVENTIONS.md``) unless an
``angular_radius`` is given: then the positions and their errors are in the same angular
unit as ``angular_radius`` (µas, mas, ...) and are divided by it,
``x_star = x / angular_radius``.  Flux is in units of the unspotted star's flux.

Encoding
--------
Files are UTF-8 text (a leading byte-order mark is allowed); line endings ``\n``,
``\r\n`` or ``\r``.  Line numbers count those line breaks, as text editors do.

Errors
------
A malformed file — missing column, non-numeric, empty or non-finite cell, ragged row, no
data, ``sigma <= 0`` or outside [1e-12, 1e100] (:data:`bayesmap.data.channels.SIGMA_MIN`,
:data:`~bayesmap.data.channels.SIGMA_MAX`, in stellar radii after ``angular_radius``), a value
with ``|value| / sigma > 1e100`` — raises :class:`DataFileError` whose message names the
file, the line (1-based) and the column.  So does a file that is not UTF-8 text: bytes
that are not UTF-8 (e.g. Latin-1), a binary file, UTF-16/32 text, or a compressed file
(gzip, bzip2, xz, zip, zstd: decompress it first); the line is that of the first
offending byte.
"""

from __future__ import annotations

import codecs
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bayesmap.data.channels import (
    RESCALE_HINT,
    AlongScanData,
    AstrometricData,
    PhotometricData,
    RadialVelocityData,
    sigma_problem,
    significance_message,
    significance_problem,
)
from bayesmap.util import validate as _validate
from bayesmap.util.types import FloatArray, PathLike

__all__ = [
    "DataFileError",
    "read_along_scan",
    "read_astrometry",
    "read_photometry",
    "read_radial_velocity",
    "write_along_scan",
    "write_astrometry",
    "write_photometry",
    "write_radial_velocity",
]

ASTROMETRY_COLUMNS = ("time", "x", "y", "sigma")
PHOTOMETRY_COLUMNS = ("time", "flux", "sigma")
ALONG_SCAN_COLUMNS = ("time", "w", "sigma", "scan_angle")
RV_COLUMNS = ("time", "rv", "sigma")


class DataFileError(ValueError):
    """A data file that cannot be read; the message names the file, the line and the column.

    Attributes
    ----------
    path : str
    line : int or None   1-based line number
    column : str or None
    """

    def __init__(self, path: PathLike, line: int | None, column: str | None, message: str) -> None:
        self.path = os.fspath(path)
        self.line = line
        self.column = column
        where = self.path
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column!r}"
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class _Table:
    path: str
    header_line: int
    columns: dict[str, FloatArray]
    lines: NDArray[np.int64]  # physical line of each row
    text: dict[str, list[str]] | None = None  # string columns (instrument labels)


# ------------------------------------------------------------------------------ text
# (magic bytes, format, command that decompresses it)
_COMPRESSED = (
    (b"\x1f\x8b", "gzip", "gunzip"),
    (b"\xfd7zXZ\x00", "xz", "unxz"),
    (b"PK\x03\x04", "zip", "unzip"),
    (b"PK\x05\x06", "zip", "unzip"),
    (b"(\xb5/\xfd", "zstd", "unzstd"),
)
_WIDE_BOMS = ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
              (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"))
# bytes that do not occur in text: C0 controls other than \t \n \v \f \r, and DEL
_CONTROL = bytes([*range(0x09), *range(0x0E, 0x20), 0x7F])


def _split_lines(text: str) -> list[str]:
    """Lines split at ``\n``, ``\r\n`` and ``\r`` only, as editors number them."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    return lines[:-1] if lines and lines[-1] == "" else lines


def _line_at(data: bytes, offset: int) -> int:
    """1-based line of byte ``offset``, counted as :func:`_split_lines` counts."""
    prefix = data[:offset].decode("utf-8", errors="replace")
    return prefix.replace("\r\n", "\n").replace("\r", "\n").count("\n") + 1


def _compression(data: bytes) -> tuple[str, str] | None:
    for magic, kind, tool in _COMPRESSED:
        if data.startswith(magic):
            return kind, tool
    # bzip2: "BZh", a block-size digit, then a block or end-of-stream magic
    if data[:3] == b"BZh" and data[3:4].isdigit() and data[4:10] in (b"1AY&SY", b"\x17rE8P\x90"):
        return "bzip2", "bunzip2"
    return None


def _looks_binary(data: bytes) -> bool:
    sample = data[:4096]
    odd = sum(sample.count(b) for b in _CONTROL) + sum(1 for b in sample if b >= 0x80)
    return b"\x00" in data or odd > 0.3 * max(len(sample), 1)


def _read_text(path: PathLike) -> list[str]:
    """The lines of a UTF-8 text file.

    Any other file raises a :class:`DataFileError` naming the line of the first bad byte.

    Raises
    ------
    DataFileError
        A compressed (gzip, bzip2, xz, zip, zstd), binary, UTF-16/32 or non-UTF-8 file.
    FileNotFoundError
        No such file.
    """
    p = os.fspath(path)
    with open(p, "rb") as fh:
        data = fh.read()
    packed = _compression(data)
    if packed is not None:
        kind, tool = packed
        raise DataFileError(p, 1, None, f"this is a {kind}-compressed file (starts with bytes "
                            f"{data[:4].hex(' ')}), not a text table; decompress it first "
                            f"(e.g. `{tool} {Path(p).name}`) and read the decompressed file")
    for bom, enc in _WIDE_BOMS:
        if data.startswith(bom):
            raise DataFileError(p, 1, None, f"expected UTF-8 text; got {enc} text (byte-order mark "
                                f"{bom.hex(' ')}): save the file as UTF-8")
    data = data.removeprefix(codecs.BOM_UTF8)
    nul = data.find(b"\x00")
    if nul >= 0:
        raise DataFileError(
            p, _line_at(data, nul), None,
            f"this looks like a binary file, not a text table: NUL byte at byte offset {nul}",
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = _line_at(data, exc.start)
        if _looks_binary(data):
            raise DataFileError(
                p, line, None,
                "this looks like a binary file, not a text table: byte "
                f"0x{data[exc.start]:02x} at byte offset {exc.start} is not UTF-8 text",
            ) from None
        start = max(data.rfind(b"\n", 0, exc.start), data.rfind(b"\r", 0, exc.start)) + 1
        shown = data[start:exc.start + 20].decode("utf-8", errors="replace").splitlines()[0][:60]
        raise DataFileError(
            p, line, None,
            f"expected UTF-8 text; got byte 0x{data[exc.start]:02x}, which is not valid UTF-8, "
            f"in {shown!r} (perhaps Latin-1 or Windows-1252): save the file as UTF-8, "
            "e.g. `iconv -f latin1 -t utf-8`",
        ) from None
    return _split_lines(text)


# ------------------------------------------------------------------------------ parsing
def _split(line: str, comma: bool) -> list[str]:
    return [f.strip() for f in line.split(",")] if comma else line.split()


def _read_csv(path: PathLike) -> tuple[int, list[str], list[tuple[int, list[str]]], bool]:
    p = os.fspath(path)
    raw = _read_text(p)
    header: list[str] | None = None
    header_line = 0
    rows: list[tuple[int, list[str]]] = []
    comma = True
    for num, text in enumerate(raw, start=1):
        s = text.strip()
        if not s or s.startswith("#"):
            continue
        if header is None:
            comma = "," in s
            header = [h.lower() for h in _split(s, comma)]
            header_line = num
        else:
            rows.append((num, _split(s, comma)))
    if header is None:
        raise DataFileError(
            p, max(len(raw), 1), None,
            "empty file: expected a header line naming the columns, then one row per epoch",
        )
    return header_line, header, rows, comma


def _parse(path: PathLike, required: Sequence[str], optional: Sequence[str] = (),
           text: Sequence[str] = (), empty_nan: bool = False) -> _Table:
    """The numeric columns ``required`` and ``optional`` and the string columns ``text`` (each
    optional) of a CSV file; ``empty_nan`` reads an empty numeric cell as NaN."""
    p = os.fspath(path)
    header_line, header, rows, comma = _read_csv(p)
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise DataFileError(p, header_line, name, "duplicate column name in the header")
        if name == "":
            raise DataFileError(
                p, header_line, f"#{len(seen) + 1}", "empty column name in the header"
            )
        seen.add(name)
    for name in required:
        if name not in header:
            raise DataFileError(
                p, header_line, name,
                f"missing column; expected columns {', '.join(required)}; "
                f"got {', '.join(header)}",
            )
    if not rows:
        raise DataFileError(p, header_line + 1, None, "no data rows after the header")
    wanted = [n for n in (*required, *optional) if n in header]
    idx = {n: header.index(n) for n in (*wanted, *(t for t in text if t in header))}
    out = {n: np.empty(len(rows)) for n in wanted}
    strings: dict[str, list[str]] = {t: [] for t in text if t in header}
    lines = np.empty(len(rows), dtype=np.int64)
    sep = "comma-separated" if comma else "whitespace-separated"
    for r, (num, fields) in enumerate(rows):
        lines[r] = num
        if len(fields) != len(header):
            if len(fields) < len(header):
                col = header[len(fields)]
            else:
                col = f"extra field {len(header) + 1}"
            raise DataFileError(p, num, col, f"ragged row: expected {len(header)} {sep} fields "
                                f"({', '.join(header)}); got {len(fields)}")
        for n in wanted:
            cell = fields[idx[n]]
            if cell == "" and empty_nan:
                cell = "nan"
            if cell == "":
                raise DataFileError(p, num, n, "empty cell; expected a number")
            try:
                out[n][r] = float(cell)
            except ValueError:
                raise DataFileError(p, num, n, f"expected a number; got {cell!r}") from None
        for t, vals in strings.items():
            cell = fields[idx[t]]
            if cell == "":
                raise DataFileError(p, num, t, "empty cell; expected a label")
            vals.append(cell)
    return _Table(p, header_line, out, lines, strings)


def _check_values(tab: _Table, positive: Sequence[str], pairs: Sequence[tuple[str, str]] = (),
                  scale: float = 1.0, nan_hint: str = "") -> None:
    """Check a table's values, raising :class:`DataFileError` at the first that fails.

    Finite cells; the ``positive`` (sigma) columns, divided by ``scale``, within the accepted
    range; ``|value| / sigma`` of each ``(value, sigma)`` pair within
    :data:`bayesmap.data.channels.MAX_SIGNIFICANCE`.  ``nan_hint`` follows the message of a
    cell that is not finite (how to drop such rows, where the reader can).
    """
    for name, arr in tab.columns.items():
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise DataFileError(tab.path, int(tab.lines[bad[0]]), name,
                                f"expected a finite number; got {float(arr[bad[0]])}"
                                + (f" ({bad.size} such rows)" if bad.size > 1 else "")
                                + nan_hint)
    for name in positive:
        if name in tab.columns:
            arr = tab.columns[name]
            problem = sigma_problem(arr / scale)
            if problem is None:
                continue
            i, expected = problem
            got = f"got {float(arr[i])!r}"
            if expected != "sigma > 0":
                if scale != 1.0:
                    got += (
                        f", {float(arr[i] / scale)!r} stellar radii "
                        f"with angular_radius={scale:g}"
                    )
                got += f"; {RESCALE_HINT}"
            raise DataFileError(tab.path, int(tab.lines[i]), name, f"expected {expected}; {got}")
    for vname, sname in pairs:
        v, sg = tab.columns[vname], tab.columns[sname]
        j = significance_problem(v, sg)
        if j is not None:
            raise DataFileError(tab.path, int(tab.lines[j]), vname,
                                significance_message(vname, float(v[j]), float(sg[j])))


def _read_ecsv(path: PathLike, required: Sequence[str], optional: Sequence[str],
               text: Sequence[str] = (), units: dict[str, str] | None = None) -> _Table:
    """As :func:`_parse`, from an ECSV file; a column named in ``units`` that carries a unit is
    converted to that unit (refused if it cannot be)."""
    p = os.fspath(path)
    raw = _read_text(p)  # encoding, binary and compression errors with a line, before astropy
    table_cls = _astropy_table("reading")
    try:
        t = table_cls.read(p, format="ascii.ecsv")
    except (ValueError, TypeError, KeyError, OSError) as exc:  # astropy's parse errors
        raise DataFileError(p, None, None, f"cannot read as ECSV: {exc}") from None
    names = {c.lower(): c for c in t.colnames}
    content = [i + 1 for i, s in enumerate(raw) if s.strip() and not s.strip().startswith("#")]
    header_line = content[0] if content else 1
    for name in required:
        if name not in names:
            raise DataFileError(
                p, header_line, name,
                f"missing column; expected columns {', '.join(required)}; "
                f"got {', '.join(t.colnames)}",
            )
    if len(t) == 0:
        raise DataFileError(p, header_line + 1, None, "no data rows after the header")
    cols: dict[str, FloatArray] = {}
    if len(content) > len(t):
        lines = np.asarray(content[1:1 + len(t)], dtype=np.int64)
    else:
        lines = np.asarray(np.arange(len(t)) + header_line + 1, dtype=np.int64)
    for name in (*required, *optional):
        if name not in names:
            continue
        col = t[names[name]]
        try:
            vals: FloatArray = np.ma.filled(np.ma.asarray(col, dtype=float), np.nan)
        except (TypeError, ValueError):
            raise DataFileError(
                p, header_line, name, f"expected a numeric column; got dtype {col.dtype}"
            ) from None
        target = (units or {}).get(name)
        if target is not None and getattr(col, "unit", None) is not None:
            try:
                vals = np.asarray(col.unit.to(target, vals), dtype=float)
            except ValueError as exc:  # astropy's UnitConversionError is one
                raise DataFileError(p, header_line, name, f"expected a unit convertible to "
                                    f"{target}; got {col.unit} ({exc})") from None
        cols[name] = np.asarray(vals, dtype=float)
    strings: dict[str, list[str]] = {}
    for name in text:
        if name in names:
            col = t[names[name]]
            vals_t = [str(v).strip() if not np.ma.is_masked(v) else "" for v in col]
            for k, v in enumerate(vals_t):
                if v in ("", "--"):
                    raise DataFileError(p, int(lines[k]), name, "empty cell; expected a label")
            strings[name] = vals_t
    return _Table(p, header_line, cols, lines, strings)


def _astropy_table(action: str) -> Any:
    try:
        from astropy.table import Table  # type: ignore[import-not-found]
    except ImportError:
        raise ImportError(f"{action} ECSV files needs astropy, which is not installed: "
                          "pip install astropy (or use CSV)") from None
    return Table


def _is_ecsv(path: PathLike) -> bool:
    return Path(os.fspath(path)).suffix.lower() == ".ecsv"


def _load(path: PathLike, required: Sequence[str], optional: Sequence[str], positive: Sequence[str],
          pairs: Sequence[tuple[str, str]] = ()) -> _Table:
    reader = _read_ecsv if _is_ecsv(path) else _parse
    tab = reader(path, required, optional)
    _check_values(tab, positive, pairs)
    return tab


def _scale(angular_radius: float | None) -> float:
    if angular_radius is None:
        return 1.0
    return _validate.positive_scalar(angular_radius, "angular_radius")


# ------------------------------------------------------------------------------ public
def read_astrometry(path: PathLike, *, angular_radius: float | None = None) -> AstrometricData:
    """Read astrometric first moments from a CSV (or ECSV) file.

    Parameters
    ----------
    path : path
        Columns ``time, x, y, sigma`` or ``time, x, y, sigma_x, sigma_y``.
    angular_radius : float, optional
        Angular stellar radius in the unit of the file's x, y and sigma (e.g. µas).
        Without it the file is taken to be in stellar radii.

    Returns
    -------
    AstrometricData
        In stellar radii: ``x / angular_radius`` etc.

    Raises
    ------
    DataFileError
        Malformed file, or not UTF-8 text (binary, compressed, Latin-1, ...); the message
        names the file, line and column.
    FileNotFoundError
        No such file.
    ValueError
        ``angular_radius`` not a positive number.
    ImportError
        An ``.ecsv`` file without astropy installed.
    """
    scale = _scale(angular_radius)
    p = os.fspath(path)
    probe = _read_ecsv if _is_ecsv(p) else _parse
    head = probe(p, ("time", "x", "y"), ("sigma", "sigma_x", "sigma_y"))
    have = head.columns
    if "sigma_x" in have or "sigma_y" in have:
        for name in ("sigma_x", "sigma_y"):
            if name not in have:
                raise DataFileError(p, head.header_line, name,
                                    "missing column; sigma_x and sigma_y must be given together")
        sx, sy = "sigma_x", "sigma_y"
    elif "sigma" in have:
        sx = sy = "sigma"
    else:
        raise DataFileError(
            p, head.header_line, "sigma",
            "missing column; expected columns time, x, y and sigma (or sigma_x, sigma_y)",
        )
    used = {k: have[k] for k in ("time", "x", "y", sx, sy)}
    tab = _Table(p, head.header_line, used, head.lines)
    _check_values(tab, (sx, sy), (("x", sx), ("y", sy)), scale)
    c = tab.columns
    return AstrometricData(
        c["time"], c["x"] / scale, c["y"] / scale, c[sx] / scale, sigma_y=c[sy] / scale
    )


def read_photometry(path: PathLike) -> PhotometricData:
    """Read a light curve with columns ``time, flux, sigma`` from a CSV (or ECSV) file.

    Raises :class:`DataFileError` for a malformed file or one that is not UTF-8 text
    (binary, compressed, Latin-1, ...), naming file, line and column; ``FileNotFoundError``
    for a missing one.
    """
    tab = _load(path, PHOTOMETRY_COLUMNS, (), ("sigma",), (("flux", "sigma"),))
    c = tab.columns
    return PhotometricData(c["time"], c["flux"], c["sigma"])


def read_along_scan(path: PathLike) -> AlongScanData:
    """Read along-scan abscissae with columns ``time, w, sigma, scan_angle``.

    An optional ``parallax_factor`` column is read as well.  The CSV/ECSV layout of
    :class:`~bayesmap.AlongScanData`: one row per CCD value, times in days (from the
    proper-motion reference epoch), ``w`` and ``sigma`` in one angular unit (mas for Gaia),
    ``scan_angle`` ψ in radians (the data's ``unit`` is then ``"mas"``, and a model needs the
    star's angular radius).  For the Gaia archive's own product use
    :func:`bayesmap.read_gaia_epoch_astrometry`.  Raises :class:`DataFileError` as the
    other readers do.
    """
    tab = _load(path, ALONG_SCAN_COLUMNS, ("parallax_factor",), ("sigma",), (("w", "sigma"),))
    c = tab.columns
    return AlongScanData(
        c["time"], c["w"], c["sigma"], c["scan_angle"], parallax_factor=c.get("parallax_factor"),
        unit="mas",
    )


def _write(
    path: PathLike, names: Sequence[str], cols: Sequence[Any], comments: Sequence[str],
    units: dict[str, str] | None = None,
) -> Path:
    """Numeric columns (and string ones, written as they are) as CSV or ECSV; ``units`` by
    column name for ECSV."""
    p = Path(os.fspath(path))
    if _is_ecsv(p):
        table_cls = _astropy_table("writing")
        t = table_cls([np.asarray(c) for c in cols], names=list(names))
        for name, unit in (units or {}).items():
            t[name].unit = unit
        t.meta["comments"] = list(comments)
        t.write(p, format="ascii.ecsv", overwrite=True)
        return p
    cells = [[str(v) for v in c] if np.asarray(c).dtype.kind in "UO"
             else [repr(float(v)) for v in np.asarray(c, dtype=float)] for c in cols]
    with open(p, "w", encoding="utf-8", newline="\n") as fh:
        fh.writelines(f"# {c}\n" for c in comments)
        fh.write(",".join(names) + "\n")
        fh.writelines(",".join(row) + "\n" for row in zip(*cells))
    return p


def write_astrometry(
    path: PathLike, data: AstrometricData, *, angular_radius: float | None = None
) -> Path:
    """Write astrometry as CSV (or ECSV for a ``.ecsv`` suffix); values are written with full
    precision (``repr``), so reading back gives identical numbers, up to one rounding when
    ``angular_radius`` converts units.

    Writes ``time, x, y, sigma`` when the x and y errors agree, else ``sigma_x, sigma_y``.
    With ``angular_radius`` the values are written in that angular unit (``x * angular_radius``).
    """
    if not isinstance(data, AstrometricData):
        raise TypeError(f"expected AstrometricData; got {type(data).__name__}")
    s = _scale(angular_radius)
    unit = "stellar radii" if angular_radius is None else f"angular units with stellar radius {s!r}"
    header = (
        "bayesmap astrometry: photocentre x, y (first moments, or (X, Y)/F as simulated), "
        f"errors in {unit}"
    )
    comments = [header]
    names: tuple[str, ...]
    cols: tuple[FloatArray, ...]
    if np.array_equal(data.sigma, data.sigma_y):
        names = ("time", "x", "y", "sigma")
        cols = (data.times, data.x * s, data.y * s, data.sigma * s)
    else:
        names = ("time", "x", "y", "sigma_x", "sigma_y")
        cols = (data.times, data.x * s, data.y * s, data.sigma * s, data.sigma_y * s)
    return _write(path, names, cols, comments)


def write_photometry(path: PathLike, data: PhotometricData) -> Path:
    """Write a light curve as CSV (or ECSV for a ``.ecsv`` suffix).

    Reading back gives identical numbers.
    """
    if not isinstance(data, PhotometricData):
        raise TypeError(f"expected PhotometricData; got {type(data).__name__}")
    comments = ["bayesmap photometry: flux in units of the unspotted star"]
    return _write(path, PHOTOMETRY_COLUMNS, (data.times, data.flux, data.sigma), comments)


def write_along_scan(path: PathLike, data: AlongScanData) -> Path:
    """Write :class:`~bayesmap.AlongScanData` in the layout :func:`read_along_scan` reads.

    Values are written with full precision.
    """
    names = ["time", "w", "sigma", "scan_angle"]
    cols = [data.times, data.w, data.sigma, data.scan_angle]
    if data.parallax_factor is not None:
        names.append("parallax_factor")
        cols.append(data.parallax_factor)
    note = (
        "bayesmap along-scan data: time [d], w and sigma [angular unit, e.g. mas], "
        "scan_angle [rad]"
    )
    return _write(path, names, cols, [note])


def read_radial_velocity(path: PathLike, *, drop_nan: bool = False) -> RadialVelocityData:
    """Read radial velocities with columns ``time, rv, sigma`` and an optional ``instrument``.

    RVs and their errors are in m/s, positive receding (an ECSV column with a unit, e.g.
    km/s, is converted to m/s); ``instrument`` labels each row's spectrograph, and each
    instrument gets its own offset.  With ``drop_nan`` rows holding NaN, inf or an empty
    cell (a spectrograph's failed exposures) are dropped with a warning instead of refused.

    Parameters
    ----------
    path : str or path-like
        A CSV or ECSV file (``#`` comments and blank lines are skipped).
    drop_nan : bool
        Drop the rows with NaN, inf or an empty cell, with a warning naming their lines.

    Returns
    -------
    RadialVelocityData
        The RVs in m/s, one channel per instrument.

    Raises
    ------
    DataFileError
        A malformed file (as the other readers), an empty instrument label, or a unit that is
        not a velocity; RVs that look like km/s (a median sigma below 1 cm/s) or like cm/s.
    FileNotFoundError
        No such file.
    """
    p = os.fspath(path)
    units = {"rv": "m/s", "sigma": "m/s"}
    tab = _read_ecsv(p, RV_COLUMNS, (), ("instrument",), units) if _is_ecsv(p) \
        else _parse(p, RV_COLUMNS, (), ("instrument",), empty_nan=drop_nan)
    keep = np.ones(tab.lines.size, dtype=bool)
    if drop_nan:
        keep = np.all([np.isfinite(v) for v in tab.columns.values()], axis=0)
        if not keep.any():
            raise DataFileError(p, tab.header_line + 1, None,
                                "every row holds NaN or inf; expected at least one finite row")
        if not keep.all():
            bad = tab.lines[~keep]
            warnings.warn(f"{p}: dropping {bad.size} row(s) with NaN, inf or an empty cell, "
                          "on line(s) "
                          f"{', '.join(map(str, bad[:10]))}{' ...' if bad.size > 10 else ''}",
                          UserWarning, stacklevel=2)
    labels = (tab.text or {}).get("instrument")
    kept = _Table(p, tab.header_line, {k: v[keep] for k, v in tab.columns.items()},
                  tab.lines[keep])
    _check_values(kept, ("sigma",), (("rv", "sigma"),),
                  nan_hint="" if drop_nan else "; a failed exposure? read_radial_velocity(..., "
                  "drop_nan=True), as bayesmap fit --rv does, drops such rows with a note")
    c = kept.columns
    inst = None if labels is None else [v for v, k in zip(labels, keep) if k]
    try:
        return RadialVelocityData(c["time"], c["rv"], c["sigma"], instrument=inst)
    except ValueError as exc:
        raise DataFileError(p, None, None, str(exc)) from None


def write_radial_velocity(path: PathLike, data: RadialVelocityData) -> Path:
    """Write :class:`~bayesmap.RadialVelocityData` in the layout :func:`read_radial_velocity`
    reads.

    Values are written with full precision, with an ``instrument`` column when the data name
    their instruments; an ``.ecsv`` path gets ECSV, which carries the unit m/s.

    Parameters
    ----------
    path : str or path-like
        The file to write (``.csv`` or ``.ecsv``); written atomically.
    data : RadialVelocityData
        The RVs (m/s) to write.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    if not isinstance(data, RadialVelocityData):
        raise TypeError(f"expected RadialVelocityData; got {type(data).__name__}")
    names: list[str] = list(RV_COLUMNS)
    cols: list[Any] = [data.times, data.rv, data.sigma]
    if len(data.instruments) > 1 or data.instruments != ("rv",):
        names.append("instrument")
        cols.append(np.asarray(data.instrument, dtype=str))
    note = "bayesmap radial velocities: time [d], rv and sigma [m/s, positive receding]"
    return _write(path, names, cols, [note], units={"rv": "m/s", "sigma": "m/s"})
