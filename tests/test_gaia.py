"""Gaia along-scan data: the container, and the DR4 EPOCH_ASTROMETRY reader in all four formats.

The files are written here, in the archive's layouts and with its quirks: CSV with
"(a, b, …)" cells and a repeated ``used_by_agis_al`` header, ECSV with "[a,b,…]" string
cells, VOTable with masked (integer) arrays, FITS with flags as the bytes 'T'/'F'.
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from astropy.io import fits
from astropy.io.votable.tree import Field, Resource, TableElement, VOTableFile
from astropy.table import Table
from astropy.time import Time, TimeDelta

import bayesmap as bm
from bayesmap.data.channels import AlongScanData
from bayesmap.data.files import DataFileError
from bayesmap.data.gaia import J2017_5_DAYS_AFTER_J2010, read_gaia_epoch_astrometry

NAN = math.nan
# the fixture's NaN and empty CCD values carry used_by_agis_al true: the reader says it drops
# them (asserted in test_reads_the_used_finite_values_of_one_source; quiet elsewhere)
pytestmark = pytest.mark.filterwarnings(
    r"ignore:.*dropping \d+ CCD value\(s\) with used_by_agis_al true:UserWarning")

SRC_A, SRC_B = 5853498713190525696, 4295806720
NS_DAY = 86_400 * 10**9
TCB_J2017_5 = 236_682_000_000_000_000  # 2739.375 d in ns


def _tcb(day: float, ccd: int) -> int:
    """obs_time_tcb (ns) of CCD ``ccd`` of a transit ``day`` days after J2017.5; exact in
    float64."""
    ns = TCB_J2017_5 + round(day * NS_DAY) + ccd * 4_400_000_000
    return ns - ns % 1024


# (source_id, obs_time_tcb [ns], centroid_pos_al [mas], centroid_pos_error_al [mas],
#  scan_pos_angle [deg], used_by_agis_al, used_by_agis_ac, parallax_factor_al,
#  obs_time_bary_corr [ns]); NaN = missing
TRANSITS: list[tuple[Any, ...]] = [
    (SRC_A, [_tcb(10.25, 0), _tcb(10.25, 1), _tcb(10.25, 2)], [0.11, -0.25, 0.3125],
     [0.05, 0.0, 0.07], [12.5, 12.5, 12.5], [True, False, True], [False, False, False], 0.61,
     123_456_789_000),
    (SRC_A, [], [], [], [], [], [], 0.2, 0),  # a wholly empty transit
    (SRC_B, [_tcb(3.0, 0), _tcb(3.0, 1)], [2.0, 2.5], [0.3, 0.3], [45.0, 45.0], [True, True],
     [True, True], 0.9, 1_000),
    (SRC_A, [_tcb(-30.5, k) for k in range(4)], [1.5, NAN, -0.7, 0.2], [0.1, 0.1, NAN, 0.1],
     [-101.25] * 4, [True, True, True, False], [True, False, True, False], -0.83, -98_765_432_000),
    (SRC_A, [NAN, NAN], [NAN, NAN], [NAN, NAN], [NAN, NAN], [True, True], [False, False], 0.1,
     5_000),  # all NaN
    (SRC_A, [_tcb(200.0, 0), NAN], [0.4, 0.9], [0.2, 0.2], [359.5, 359.5], [True, True],
     [True, True], 0.05, 400_000_000_000),  # the second CCD has no time
    (SRC_B, [_tcb(-7.0, 0)], [-1.0], [0.4], [-3.0], [False], [False], 0.4, 2_000),
]
FIELDS = ("source_id", "obs_time_tcb", "centroid_pos_al", "centroid_pos_error_al", "scan_pos_angle",
          "used_by_agis_al", "used_by_agis_ac", "parallax_factor_al", "obs_time_bary_corr")
ARRAYS = FIELDS[1:7]


def _expected(source: int, transits: list[tuple[Any, ...]] = TRANSITS) -> dict[str, np.ndarray]:
    """The used, finite CCD values of ``source``, by hand, in time order; times through
    astropy.time."""
    j2010 = Time("2010-01-01T00:00:00", scale="tcb")
    j2017_5 = Time(2017.5, format="jyear", scale="tcb")
    rows = []
    for sid, tcb, pos, err, psi, used, _, plx, bary in transits:
        for k in range(len(tcb)):
            values = (tcb[k], pos[k], err[k], psi[k])
            if sid == source and used[k] and all(math.isfinite(v) for v in values):
                ns = int(tcb[k]) + bary
                t = j2010 + TimeDelta(ns // NS_DAY, (ns % NS_DAY) / NS_DAY,
                                      format="jd", scale="tcb")
                rows.append(((t - j2017_5).to_value("d"), pos[k], err[k],
                             math.radians(psi[k]), plx))
    rows.sort()
    t, w, s, a, f = (np.array(c) for c in zip(*rows, strict=True))
    return {"times": t, "w": w, "sigma": s, "scan_angle": a, "parallax_factor": f}


# ----------------------------------------------------------------------------- writers
def _text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    return repr(v) if isinstance(v, float) else str(v)


def write_csv(path: Path, transits: list[tuple[Any, ...]] = TRANSITS,
              names: tuple[str, ...] = FIELDS) -> Path:
    """The archive's CSV: arrays as quoted "(a, b, …)"; the AC flags' header repeats
    ``used_by_agis_al``."""
    header = ["used_by_agis_al" if n == "used_by_agis_ac" else n for n in names]
    lines = [",".join(header)]
    for tr in transits:
        cells = []
        for name, v in zip(FIELDS, tr, strict=True):
            if name not in names:
                continue
            cells.append('"(' + ", ".join(map(_text, v)) + ')"' if name in ARRAYS else _text(v))
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ecsv(path: Path, transits: list[tuple[Any, ...]] = TRANSITS) -> Path:
    """ECSV as the archive writes it: every array a "[a,b,…]" string column."""
    t = Table()
    for j, name in enumerate(FIELDS):
        col = [tr[j] for tr in transits]
        if name in ARRAYS:
            col = ["[" + ",".join("null" if name == "obs_time_tcb" and _text(v) == "NaN"
                                  else _text(v) for v in c)
                   + "]" for c in col]
        t[name] = col
    t.write(path, format="ascii.ecsv")
    assert "datatype: string" in path.read_text()
    return path


VOT_TYPES = {"source_id": ("long", None), "obs_time_tcb": ("long", "*"),
             "centroid_pos_al": ("double", "*"), "centroid_pos_error_al": ("double", "*"),
             "scan_pos_angle": ("double", "*"),
             "used_by_agis_al": ("boolean", "*"), "used_by_agis_ac": ("boolean", "*"),
             "parallax_factor_al": ("double", None), "obs_time_bary_corr": ("long", None)}
VOT_UNITS = {"obs_time_tcb": "ns", "centroid_pos_al": "mas", "centroid_pos_error_al": "mas",
             "scan_pos_angle": "deg", "obs_time_bary_corr": "ns"}
TCB_NULL = -1


def write_votable(path: Path, transits: list[tuple[Any, ...]] = TRANSITS,
                  fmt: str = "tabledata") -> Path:
    """A VOTable through astropy's writer; obs_time_tcb is a masked integer array (null -1)."""
    vot = VOTableFile()
    resource = Resource()
    vot.resources.append(resource)
    table = TableElement(vot)
    resource.tables.append(table)
    for name in FIELDS:
        datatype, arraysize = VOT_TYPES[name]
        field = Field(vot, name=name, datatype=datatype, arraysize=arraysize,
                      unit=VOT_UNITS.get(name))
        if name == "obs_time_tcb":
            field.values.null = TCB_NULL
        table.fields.append(field)
    table.create_arrays(len(transits))
    for i, tr in enumerate(transits):
        row = []
        for name, v in zip(FIELDS, tr, strict=True):
            # the tabledata writer ignores a mask: the null must be in the data
            if name == "obs_time_tcb":
                missing = np.array([isinstance(x, float) and math.isnan(x) for x in v], dtype=bool)
                ints = np.array([TCB_NULL if m else x for x, m in zip(v, missing, strict=True)],
                                dtype=np.int64)
                row.append(np.ma.array(ints, mask=missing))
            elif name in ARRAYS:
                dtype = bool if name.startswith("used") else np.float64
                arr = np.array(v, dtype=dtype)
                row.append(np.ma.array(arr, mask=np.zeros(arr.shape, bool) if dtype is bool
                                       else np.isnan(arr)))
            else:
                row.append(v)
        table.array[i] = tuple(row)
    table.format = fmt
    vot.to_xml(str(path))
    return path


def write_fits(path: Path, transits: list[tuple[Any, ...]] = TRANSITS, pos_unit: str = "mas",
               flags: str = "bytes", al_bytes: list[list[int]] | None = None) -> Path:
    """FITS with variable-length arrays; the flags are bytes 'T'/'F' (84/70), or FITS logicals.

    ``al_bytes`` replaces the bytes of ``used_by_agis_al``, row by row.
    """
    scale = {"mas": 1.0, "uas": 1000.0}[pos_unit]
    cols = []
    for j, name in enumerate(FIELDS):
        values = [tr[j] for tr in transits]
        if name == "source_id":
            cols.append(fits.Column(name=name, format="K", array=np.array(values, dtype=np.int64)))
        elif name in ("parallax_factor_al", "obs_time_bary_corr"):
            cols.append(fits.Column(name=name, format="D", array=np.array(values, dtype=float),
                                    unit=VOT_UNITS.get(name)))
        elif name.startswith("used") and flags == "logical":
            data = [np.array(v, dtype=bool) for v in values]
            cols.append(fits.Column(name=name, format="PL()", array=np.array(data, dtype=object)))
        elif name.startswith("used"):
            raw = al_bytes if name == "used_by_agis_al" and al_bytes is not None else [
                [84 if b else 70 for b in v] for v in values]
            data = [np.array(v, dtype=np.uint8) for v in raw]
            cols.append(fits.Column(name=name, format="PB()", array=np.array(data, dtype=object)))
        else:
            factor = scale if name in ("centroid_pos_al", "centroid_pos_error_al") else 1.0
            unit = (pos_unit
                    if factor != 1.0 or name in ("centroid_pos_al", "centroid_pos_error_al")
                    else None)
            data = [np.array(v, dtype=float) * factor for v in values]
            cols.append(fits.Column(name=name, format="PD()", array=np.array(data, dtype=object),
                                    unit=unit or VOT_UNITS.get(name)))
    fits.BinTableHDU.from_columns(cols).writeto(path)
    return path


WRITERS: dict[str, Callable[[Path], Path]] = {
    "csv": lambda d: write_csv(d / "epoch_astrometry.csv"),
    "ecsv": lambda d: write_ecsv(d / "epoch_astrometry.ecsv"),
    "vot": lambda d: write_votable(d / "epoch_astrometry.vot"),
    "vot-binary2": lambda d: write_votable(d / "epoch_astrometry.xml", fmt="binary2"),
    "fits": lambda d: write_fits(d / "epoch_astrometry.fits"),
}


def _check(data: AlongScanData, expected: dict[str, np.ndarray]) -> None:
    assert isinstance(data, AlongScanData) and len(data) == expected["times"].size
    np.testing.assert_allclose(data.times, expected["times"], rtol=0, atol=1e-9)
    for name in ("w", "sigma", "scan_angle", "parallax_factor"):
        np.testing.assert_allclose(getattr(data, name), expected[name], rtol=1e-15, atol=0,
                                   err_msg=name)
    assert data.reference_epoch == 0.0


# ----------------------------------------------------------------------------- the reader
def test_j2017_5_is_2739_375_days_after_j2010_tcb() -> None:
    j2010 = Time("2010-01-01T00:00:00", scale="tcb")
    assert j2010.jd == 2455197.5 and Time(2010.0, format="jyear", scale="tcb").jd == j2010.jd
    assert ((Time(2017.5, format="jyear", scale="tcb") - j2010).to_value("d")
            == J2017_5_DAYS_AFTER_J2010 == 2739.375)


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_reads_the_used_finite_values_of_one_source(tmp_path: Path, fmt: str) -> None:
    path = WRITERS[fmt](tmp_path)
    # the used values that are NaN or empty are dropped, and said
    with pytest.warns(UserWarning, match=r"dropping 5 CCD value\(s\) with used_by_agis_al true "
                      r"whose position, error, scan angle or time is missing .* rows 3, 4, 5\)"):
        a = read_gaia_epoch_astrometry(path, source_id=SRC_A)
    _check(a, _expected(SRC_A))
    _check(read_gaia_epoch_astrometry(path, source_id=np.int64(SRC_B)), _expected(SRC_B))


def test_expected_values_by_hand() -> None:
    """The oracle itself: four used, finite values of source A, in time order."""
    e = _expected(SRC_A)
    np.testing.assert_array_equal(e["w"], [1.5, 0.11, 0.3125, 0.4])
    np.testing.assert_allclose(e["times"][1],
                               10.25 + (_tcb(10.25, 0) - TCB_J2017_5 - round(10.25 * NS_DAY)
                                        + 123_456_789_000) / NS_DAY,
                               atol=1e-12)
    np.testing.assert_array_equal(e["parallax_factor"], [-0.83, 0.61, 0.61, 0.05])


def test_all_formats_give_the_same_data(tmp_path: Path) -> None:
    reads = [read_gaia_epoch_astrometry(WRITERS[f](tmp_path), source_id=SRC_A) for f in WRITERS]
    for d in reads[1:]:
        for name in ("times", "w", "sigma", "scan_angle", "parallax_factor"):
            np.testing.assert_array_equal(getattr(d, name), getattr(reads[0], name), err_msg=name)


def test_csv_repeated_header_first_is_along_scan(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "g.csv")
    assert path.read_text().splitlines()[0].count("used_by_agis_al") == 2
    # astropy renames the repeat
    assert Table.read(path, format="ascii.csv").colnames[6] == "used_by_agis_al_1"
    # AC flags are all false in the first transit; AL flags select CCDs 0 and 2
    d = read_gaia_epoch_astrometry(path, source_id=SRC_A)
    assert 0.11 in d.w and 0.3125 in d.w and -0.25 not in d.w


def test_single_source_needs_no_source_id(tmp_path: Path) -> None:
    only_a = [tr for tr in TRANSITS if tr[0] == SRC_A]
    _check(read_gaia_epoch_astrometry(write_csv(tmp_path / "a.csv", only_a)), _expected(SRC_A))
    _check(read_gaia_epoch_astrometry(write_fits(tmp_path / "a.fits", only_a)), _expected(SRC_A))


@pytest.mark.filterwarnings("ignore:'uas' did not parse as fits unit")
def test_gzipped_fits_and_units_are_converted(tmp_path: Path) -> None:
    import gzip

    raw = write_fits(tmp_path / "uas.fits", pos_unit="uas").read_bytes()
    gz = tmp_path / "uas.fits.gz"
    gz.write_bytes(gzip.compress(raw))
    d = read_gaia_epoch_astrometry(gz, source_id=SRC_A)
    _check(d, _expected(SRC_A))


def test_fits_logical_flags(tmp_path: Path) -> None:
    path = write_fits(tmp_path / "logical.fits", flags="logical")
    assert Table.read(path)["used_by_agis_al"][0].dtype == bool
    assert (Table.read(write_fits(tmp_path / "bytes.fits"))["used_by_agis_al"][0].tolist()
            == [84, 70, 84])
    _check(read_gaia_epoch_astrometry(path, source_id=SRC_A), _expected(SRC_A))


def test_votable_integer_arrays_are_masked_not_filled(tmp_path: Path) -> None:
    path = write_votable(tmp_path / "g.vot")
    col = Table.read(path)["obs_time_tcb"]
    cell = col[5]  # the transit whose second CCD has no time
    assert (isinstance(cell, np.ma.MaskedArray) and cell.dtype.kind == "i"
            and cell.mask.tolist() == [False, True])
    assert col[1].dtype == np.float64 and col[1].size == 0  # astropy's empty integer array is float
    assert np.all(np.abs(read_gaia_epoch_astrometry(path, source_id=SRC_A).times) < 1000)


def test_missing_parallax_factor_drops_with_a_warning(tmp_path: Path) -> None:
    transits = [tr[:7] + (NAN,) + tr[8:] if i == 0 else tr for i, tr in enumerate(TRANSITS)]
    path = write_csv(tmp_path / "g.csv", transits)
    with pytest.warns(UserWarning, match=r"dropping 2 used CCD value\(s\) whose transit has no "
                                         r"parallax_factor_al \(table rows 0\)"):
        d = read_gaia_epoch_astrometry(path, source_id=SRC_A)
    np.testing.assert_array_equal(d.w, [1.5, 0.4])


# ----------------------------------------------------------------------------- reader errors
def _raises(path: Path, match: str, column: str | None = None, **kwargs: Any) -> DataFileError:
    with pytest.raises(DataFileError, match=match) as info:
        read_gaia_epoch_astrometry(path, **kwargs)
    assert str(info.value).startswith(str(path)), str(info.value)
    assert info.value.column == column
    return info.value


def test_several_sources_need_source_id(tmp_path: Path) -> None:
    for write in WRITERS.values():
        path = write(tmp_path)
        _raises(path, rf"holds 2 sources \({SRC_A}, {SRC_B}\); pass source_id=", "source_id")
        _raises(path, rf"no rows with source_id 12; the file holds source_id {SRC_A}, {SRC_B}",
                "source_id", source_id=12)


@pytest.mark.parametrize("bad", ["5853498713190525696", 1.0, True])
def test_source_id_must_be_an_integer(tmp_path: Path, bad: Any) -> None:
    with pytest.raises(TypeError, match="expected source_id to be an integer"):
        read_gaia_epoch_astrometry(write_csv(tmp_path / "g.csv"), source_id=bad)


def test_unknown_suffix_missing_file_and_unreadable_files(tmp_path: Path) -> None:
    _raises(write_csv(tmp_path / "g.txt"), r"unknown format: expected .* suffix \.csv, \.ecsv")
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_gaia_epoch_astrometry(tmp_path / "absent.csv")
    for name in ("junk.fits", "junk.vot", "junk.ecsv"):
        (tmp_path / name).write_text("this is not a table\n\x00\x01")
        _raises(tmp_path / name, "cannot read as")


@pytest.mark.parametrize("column", ["source_id", "obs_time_tcb", "centroid_pos_al",
                                    "centroid_pos_error_al", "scan_pos_angle", "used_by_agis_al",
                                    "parallax_factor_al", "obs_time_bary_corr"])
def test_missing_column_is_named(tmp_path: Path, column: str) -> None:
    names = tuple(n for n in FIELDS
                  if n != column and not (column == "used_by_agis_al" and n == "used_by_agis_ac"))
    _raises(write_csv(tmp_path / "g.csv", names=names),
            rf"missing column '{column}'; expected the EPOCH_", column)


def test_header_only_file(tmp_path: Path) -> None:
    _raises(write_csv(tmp_path / "g.csv", []), "no transits")


def test_no_usable_value(tmp_path: Path) -> None:
    unused = [tr[:5] + ([False] * len(tr[1]),) + tr[6:] for tr in TRANSITS]
    _raises(write_ecsv(tmp_path / "u.ecsv", unused),
            rf"no usable CCD value for source_id {SRC_A}: 5 transit\(s\), "
            r"11 CCD value\(s\), none has used_by_agis_al true", source_id=SRC_A)
    nan_only = [TRANSITS[1], TRANSITS[4]]
    _raises(write_csv(tmp_path / "n.csv", nan_only),
            r"2 with used_by_agis_al true, none with a finite position")
    no_plx = [tr[:7] + (NAN,) + tr[8:] for tr in nan_only + [TRANSITS[0]]]
    _raises(write_csv(tmp_path / "p.csv", no_plx), "lacks its parallax factor",
            "parallax_factor_al")


def _edit_csv(tmp_path: Path, old: str, new: str) -> Path:
    path = write_csv(tmp_path / "g.csv")
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(("old", "new", "column", "match"), [
    ('"(0.11, -0.25, 0.3125)"', '"(0.11, abc, 0.3125)"', "centroid_pos_al",
     (r"expected an array of numbers like '\(1.5, 2.0, NaN\)' in table row 0; "
      r"got '\(0.11, abc, 0.3125\)'")),
    ('"(0.11, -0.25, 0.3125)"', '"(0.11, -0.25, 0.3125"', "centroid_pos_al", "in table row 0"),
    ('"(true, false, true)"', '"(yes, no, yes)"', "used_by_agis_al",
     r"expected an array of flags like '\(true, false\)' in table row 0"),
    ('"(0.11, -0.25, 0.3125)"', '"(0.11, -0.25)"', None,
     ("expected per-CCD arrays of one length in table row 0; "
      "got centroid_pos_al 2, centroid_pos_error_al 3")),
    ('"(0.05, 0.0, 0.07)"', '"(-0.05, 0.0, 0.07)"', "centroid_pos_error_al",
     r"expected sigma > 0 \(mas\); got -0.05 at table row 0, CCD 0"),
    ('"(0.05, 0.0, 0.07)"', '"(1e-13, 0.0, 0.07)"', "centroid_pos_error_al",
     r"expected sigma in \[1e-12, 1e\+100\] \(mas\); got 1e-13 at table row 0, CCD 0"),
    ('"(12.5, 12.5, 12.5)"', '"(12.5, 12.5, 360.0)"', "scan_pos_angle",
     r"expected degrees in \[-360, 360\); got 360.0 at table row 0, CCD 2"),
    ('"(0.11, -0.25, 0.3125)"', '"(1e300, -0.25, 0.3125)"', "centroid_pos_al",
     r"\|centroid_pos_al\| / sigma <= 1e\+100 .* at table row 0, CCD 0"),
    (",0.61,", ',"(0.61, 0.7)",', "parallax_factor_al",
     "expected one value per transit in table row 0; got 2"),
    (",0.61,", ",abc,", "parallax_factor_al", "expected an array of numbers"),
])
def test_bad_cells_are_named(tmp_path: Path, old: str, new: str, column: str | None,
                             match: str) -> None:
    _raises(_edit_csv(tmp_path, old, new), match, column, source_id=SRC_A)


@pytest.mark.parametrize(("old", "new"), [
    ('"(true, false, true)"', "TFT"),  # FITS character flags
    ('"(true, false, true)"', '"[1,0,1]"'),
    ('"(0.11, -0.25, 0.3125)"', '"0.11 -0.25 0.3125"'),  # VOTable TABLEDATA style
    ('"(0.11, -0.25, 0.3125)"', '"[0.11,-0.25,0.3125]"'),
])
def test_other_array_spellings(tmp_path: Path, old: str, new: str) -> None:
    _check(read_gaia_epoch_astrometry(_edit_csv(tmp_path, old, new), source_id=SRC_A),
           _expected(SRC_A))


@pytest.mark.parametrize("suffix", [".votable", ".VOT"])
def test_votable_suffixes(tmp_path: Path, suffix: str) -> None:
    _check(read_gaia_epoch_astrometry(write_votable(tmp_path / f"g{suffix}"), source_id=SRC_A),
           _expected(SRC_A))


def test_fit_suffix(tmp_path: Path) -> None:
    _check(read_gaia_epoch_astrometry(write_fits(tmp_path / "g.fit"), source_id=SRC_A),
           _expected(SRC_A))


def test_unused_values_are_not_checked(tmp_path: Path) -> None:
    # CCD 1 of transit 0 is unused and has error 0.0: no error
    assert 0.0 in TRANSITS[0][3] and not TRANSITS[0][5][1]
    read_gaia_epoch_astrometry(write_csv(tmp_path / "g.csv"), source_id=SRC_A)


def test_source_id_column_problems(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "g.csv")
    text = path.read_text()
    path.write_text(text.replace(f"\n{SRC_B},", "\n,", 1))
    _raises(path, "expected a source_id in every row; table row 2 has none", "source_id")
    path.write_text(text.replace(f"\n{SRC_A},", f"\n{SRC_A}.0,"))
    _raises(path, "expected an integer source_id column; got dtype float64", "source_id")
    path.write_text(text.replace(f"\n{SRC_A},", "\nGaia DR4 1,", 1))
    _raises(path, "expected integer source ids", "source_id")


def test_numeric_flags_other_than_0_1_84_70_are_refused(tmp_path: Path) -> None:
    al = [[84 if b else 70 for b in tr[5]] for tr in TRANSITS]
    al[0] = [84, 5, 70]
    path = write_fits(tmp_path / "g.fits", al_bytes=al)
    _raises(path, r"expected flags \(true/false, 1/0, or FITS 'T'/'F' = 84/70\) in table row 0; "
            r"got 5 at CCD 1",
            "used_by_agis_al", source_id=SRC_A)


@pytest.mark.filterwarnings("ignore:'furlong_per_fortnight' did not parse as fits unit")
def test_unknown_unit_is_assumed_with_a_warning(tmp_path: Path) -> None:
    path = write_fits(tmp_path / "g.fits")
    with fits.open(path, mode="update") as hdul:
        hdul[1].header["TUNIT3"] = "furlong_per_fortnight"
        assert hdul[1].header["TTYPE3"] == "centroid_pos_al"
    with pytest.warns(UserWarning,
                      match="column 'centroid_pos_al' has unit 'furlong_per_fortnight', which "
                      "astropy does not know; taking it to be in mas") as record:
        d = read_gaia_epoch_astrometry(path, source_id=SRC_A)
    # stacklevel: the warning points at the caller
    assert any(r.filename == __file__ for r in record)
    _check(d, _expected(SRC_A))


def test_unit_that_does_not_convert(tmp_path: Path) -> None:
    path = write_fits(tmp_path / "g.fits")
    with fits.open(path, mode="update") as hdul:
        hdul[1].header["TUNIT5"] = "kg"
        assert hdul[1].header["TTYPE5"] == "scan_pos_angle"
    _raises(path, "expected a unit convertible to deg; got kg", "scan_pos_angle", source_id=SRC_A)


# ----------------------------------------------------------------------------- AlongScanData
def test_along_scan_data_attributes_and_channel(rng: np.random.Generator) -> None:
    t = np.sort(rng.uniform(-500, 500, 8))
    psi = rng.uniform(-np.pi, np.pi, 8)
    f = rng.uniform(-1, 1, 8)
    d = AlongScanData(t, np.arange(8.0), 0.2, psi, f, reference_epoch=3.0)
    assert len(d) == 8 and d.reference_epoch == 3.0 and np.all(d.sigma == 0.2)
    np.testing.assert_array_equal(d.parallax_factor, f)
    assert d.parallax_factor is not None
    for a in (d.times, d.w, d.sigma, d.scan_angle, d.parallax_factor):
        assert not a.flags.writeable
    (ch,) = d.channels()
    assert ch.name == "w" and ch.frame == "sky" and ch.projection.shape == (8, 3)
    np.testing.assert_allclose(ch.projection,
                               np.stack([-np.sin(psi), np.cos(psi), np.zeros(8)], axis=1))
    np.testing.assert_array_equal(ch.values, d.w)
    assert "N=8" in repr(d) and AlongScanData(t, t, 1.0, psi).parallax_factor is None


@pytest.mark.parametrize("omega", [0.0, 0.7, 3.5])
def test_projection_matches_design_matrix_along_scan(rng: np.random.Generator,
                                                     omega: float) -> None:
    L, beta, n = 3, 0.4, 7
    t = rng.uniform(0, 2, n)
    psi = rng.uniform(-2 * np.pi, 2 * np.pi, n)
    c = rng.normal(size=bm.n_coeffs(L))
    A = bm.design_matrix(L, beta, t, kind="astrometry") @ c
    X, Y = A[:n], A[n:]
    # the sky frame: (X'', Y'') = (X cos Ω − Y sin Ω, X sin Ω + Y cos Ω); at Ω = 0 it is (X, Y)
    sky = np.stack([X * np.cos(omega) - Y * np.sin(omega),
                    X * np.sin(omega) + Y * np.cos(omega),
                    np.ones(n)], 1)
    (ch,) = AlongScanData(t, np.zeros(n), 1.0, psi).channels()
    w = np.einsum("kj,kj->k", ch.projection, sky)
    along = bm.design_matrix(L, beta, t, kind="along_scan", position_angle=omega,
                             scan_angle=psi) @ c
    np.testing.assert_allclose(w, along, rtol=1e-12, atol=1e-14)
    if omega == 0.0:
        np.testing.assert_allclose(w, -np.sin(psi) * X + np.cos(psi) * Y, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(w, X * np.sin(-psi) + Y * np.cos(-psi), rtol=1e-12, atol=1e-14)


def test_nuisance_design_with_and_without_parallax() -> None:
    t = np.array([0.0, 365.25, -730.5])
    psi = np.array([0.0, np.pi / 2, np.pi / 6])
    f = np.array([0.3, -0.4, 0.9])
    names, D = AlongScanData(t + 10.0, np.zeros(3), 1.0, psi, f,
                             reference_epoch=10.0).nuisance_design()
    assert names == ("ra_offset", "dec_offset", "parallax", "pmra", "pmdec")
    s, c, tau = np.sin(psi), np.cos(psi), np.array([0.0, 1.0, -2.0])
    np.testing.assert_allclose(D, np.stack([s, c, f, tau * s, tau * c], axis=1), atol=1e-15)
    # a star offset 1 mas east moves w by sin ψ: the conventions' w = Δα* sin ψ + Δδ cos ψ
    np.testing.assert_allclose(D[1, :2], [1.0, 0.0], atol=1e-15)
    names4, D4 = AlongScanData(t, np.zeros(3), 1.0, psi).nuisance_design()
    assert names4 == ("ra_offset", "dec_offset", "pmra", "pmdec")
    np.testing.assert_allclose(D4, D[:, [0, 1, 3, 4]], atol=1e-15)
    assert not D.flags.writeable


def test_along_scan_nan_rows_drop_together() -> None:
    t = np.arange(5.0)
    w = np.array([0.0, NAN, 1.0, 2.0, 3.0])
    f = np.array([0.1, 0.2, 0.3, np.inf, 0.5])
    with pytest.raises(ValueError,
                       match=r"got NaN or inf in 2 row\(s\): 1, 3 \(pass drop_nan=True"):
        AlongScanData(t, w, 1.0, np.zeros(5), f)
    with pytest.warns(UserWarning,
                      match=r"dropping 2 non-finite row\(s\) from along-scan data: 1, 3"):
        d = AlongScanData(t, w, 1.0, np.array([0.0, NAN, 1.0, 2.0, 3.0]), f, drop_nan=True)
    np.testing.assert_array_equal(d.times, [0, 2, 4])
    np.testing.assert_array_equal(d.parallax_factor, [0.1, 0.3, 0.5])
    np.testing.assert_array_equal(d.scan_angle, [0.0, 1.0, 3.0])


@pytest.mark.parametrize(("kwargs", "exc", "match"), [
    ({"scan_angle": [0.0, 2 * np.pi, 0.0]}, ValueError,
     (r"expected along-scan data scan_angle in \[-2π, 2π\) \(radians\); "
      r"got 6.28\d+ at row 1 \(degrees\?")),
    ({"scan_angle": [0.0, 0.0, -7.0]}, ValueError,
     r"scan_angle in \[-2π, 2π\) \(radians\); got -7.0 at row 2"),
    ({"scan_angle": [0.0, 45.0, 0.0]}, ValueError, "got 45.0 at row 1"),
    ({"scan_angle": [0.0, 0.0]}, ValueError,
     r"scan_angle of shape \(3,\) matching times \(N=3\); got \(2,\)"),
    ({"scan_angle": [0.0, 1j, 0.0]}, ValueError, "expected along-scan data scan_angle to be real"),
    ({"scan_angle": ["a", "b", "c"]}, ValueError, "scan_angle to be numeric"),
    ({"times": [0.0, 1.0 + 0j, 2.0]}, ValueError, "expected along-scan data times to be real"),
    ({"times": [[0.0, 1.0, 2.0]]}, ValueError, r"times of shape \(N,\); got \(1, 3\)"),
    ({"times": [], "w": [], "scan_angle": [], "parallax_factor": []}, ValueError,
     "at least one epoch"),
    ({"w": np.array([1, 2, 3], dtype=complex)}, ValueError, "along-scan data w to be real"),
    ({"w": [1.0, 2.0]}, ValueError, r"w of shape \(3,\) matching times \(N=3\); got \(2,\)"),
    ({"w": [1.0, 1e120, 0.0]}, ValueError, r"\|along-scan data w\| / sigma <= 1e\+100 .* at row 1"),
    ({"sigma": [0.1, 0.0, 0.1]}, ValueError, r"sigma > 0; got 0.0 at row 1"),
    ({"sigma": [0.1, 0.1, 1e-13]}, ValueError, r"sigma in \[1e-12, 1e\+100\]; got 1e-13 at row 2"),
    ({"sigma": 1j}, ValueError, "sigma to be real"),
    ({"parallax_factor": [0.1, 0.2]}, ValueError,
     r"parallax_factor of shape \(3,\) matching times"),
    ({"parallax_factor": [0.1, 0.2j, 0.3]}, ValueError, "parallax_factor to be real"),
    ({"reference_epoch": NAN}, ValueError, "reference_epoch to be a finite number; got nan"),
    ({"reference_epoch": 1j}, ValueError, "reference_epoch to be real"),
    ({"reference_epoch": "J2017.5"}, ValueError,
     "reference_epoch to be a finite number; got 'J2017.5'"),
])
def test_along_scan_data_refuses_bad_input(kwargs: dict[str, Any], exc: type[Exception],
                                           match: str) -> None:
    args: dict[str, Any] = {"times": [0.0, 1.0, 2.0], "w": [0.1, 0.2, 0.3], "sigma": 0.1,
                            "scan_angle": [0.0, 1.0, -1.0], "parallax_factor": [0.5, 0.5, 0.5]}
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        AlongScanData(**args)


def test_cells_that_are_neither_text_nor_numbers() -> None:
    from bayesmap.data import gaia

    with pytest.raises(DataFileError, match=r"g.vot, column 'centroid_pos_al': expected an array "
                       r"of numbers in table row 4; got \{'a': 1\}"):
        gaia._float_cell("g.vot", "centroid_pos_al", 4, {"a": 1})
    with pytest.raises(DataFileError,
                       match=r"g.vot, column 'used_by_agis_al': expected flags in table row 2"):
        gaia._flag_cell("g.vot", "used_by_agis_al", 2, {"a": 1})


# ----------------------------------------------------------------------- the real sample
# ESA's gaiasupdate sample (tests/data/gaiasupdate/NOTICE.md): one source, 79 transits.
SAMPLE_DIR = Path(__file__).parent / "data" / "gaiasupdate"
SAMPLE_CSV = SAMPLE_DIR / "epoch_astrometry_sample.csv"
SAMPLE_ECSV = SAMPLE_DIR / "epoch_astrometry_sample.ecsv"
SAMPLE_USED = 672  # CCD values with used_by_agis_al true (all finite)
# gaiasupdate tests/test_gacs_interface.py: [Δα*, Δδ (mas), ϖ (mas), μα*, μδ (mas/yr)]
ESA_PARAMETERS = {
    "csv": [-1.48336910e-03, -3.85162037e-03, 3.07244859e00, -9.89371411e00, 6.01353995e00],
    "ecsv": [-1.48337410e-03, -3.85162113e-03, 3.07244857e00, -9.89371411e00, 6.01353995e00],
}


def _wls(design: np.ndarray, w: np.ndarray, var: np.ndarray,
         weight: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted least squares with weights ``weight / var``: parameters, residuals, normal
    matrix."""
    k = (np.ones_like(w) if weight is None else weight) / var
    normal = design.T @ (design * k[:, None])
    p = np.linalg.solve(normal, design.T @ (k * w))
    return p, w - design @ p, normal


def _decay_downweight(z: np.ndarray) -> np.ndarray:
    """AGIS's decay downweight of normalised residuals (gaiasupdate solver.decay_downweight)."""
    x = np.abs(z)
    a, b = 1.77373519609519, 1.14161463726663
    return np.where(x <= 2, 1.0, np.where(x < 3, 1 - a * (x - 2) ** 2 + b * (x - 2) ** 3,
                                          np.exp(-x / 3)))


def _agis_robust_fit(design: np.ndarray, w: np.ndarray,
                     sigma: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """The source update gaiasupdate's test computes (``DesignEquation.solve()``, i.e.
    ``solve_like_agis`` without a given variance): an excess-source variance estimated from
    the data (not the file's ``agis_source_excess_noise``) and AGIS decay downweights,
    iterated as in its ``calculate_estimate`` and ``calculate_excess_source_noise``.

    Returns the parameters, the excess source noise (mas) and the downweights.
    """
    var, n, npar = sigma**2, w.size, design.shape[1]

    def dof(weight: np.ndarray) -> int:
        return n - npar - int(np.sum(weight < 0.2))

    def ssr(weight: np.ndarray, esv: float) -> tuple[float, float]:
        _, r, _ = _wls(design, w, var + esv, weight)
        return (float(np.sum(weight * r**2 / (var + esv))),
                -float(np.sum(weight * r**2 / (var + esv) ** 2)))

    def improved(weight: np.ndarray, esv: float, nu: int) -> float:
        s, ds = ssr(weight, esv)
        return max(esv - s / ds * (s / nu - 1.0), 0.0)

    weight, esv = np.ones(n), 0.0
    if ssr(weight, 0.0)[0] > dof(weight):
        q = np.quantile(w, [1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6])  # from the prefit residuals
        esv = (0.5 * (q[4] - q[0]) + abs(q[2])) ** 2
        delta = esv
        weight = _decay_downweight(w / np.sqrt(var + esv))
        nu = dof(weight)
        for _ in range(30):
            if abs(delta) <= 1e-6 * esv:
                break
            old, esv = esv, improved(weight, esv, nu)
            _, r, _ = _wls(design, w, var + esv, weight)
            weight = _decay_downweight(r / np.sqrt(var + esv))
            nu, delta = dof(weight), esv - old
        esv, nu = 0.0, dof(weight)  # the excess noise again, at these downweights
        if ssr(weight, 0.0)[0] > nu:
            esv = improved(weight, 0.0, nu)
            delta = esv
            for _ in range(10):
                if abs(delta) <= 1e-6 * esv:
                    break
                old, esv = esv, improved(weight, esv, nu)
                delta = esv - old
    p, _, _ = _wls(design, w, var + esv, weight)
    return p, math.sqrt(esv), weight


def test_real_sample_reads_the_same_in_csv_and_ecsv() -> None:
    csv = read_gaia_epoch_astrometry(SAMPLE_CSV)
    ecsv = read_gaia_epoch_astrometry(SAMPLE_ECSV)
    for data in (csv, ecsv):
        assert len(data) == SAMPLE_USED
        assert np.all(np.diff(data.times) >= 0)
        assert np.all(data.sigma > 0)
        assert data.parallax_factor is not None and np.all(np.isfinite(data.parallax_factor))
        assert data.reference_epoch == 0.0
    # the ECSV prints float32 cells in full (the CSV shortest), so agree to float32 precision
    np.testing.assert_allclose(ecsv.times, csv.times, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(ecsv.w, csv.w)
    np.testing.assert_allclose(ecsv.sigma, csv.sigma, rtol=1e-7)
    np.testing.assert_array_equal(ecsv.scan_angle, csv.scan_angle)
    # within DR4's span (2014-07-25 to 2020-01-20), from J2017.5: 2014.81 to 2019.93
    assert -2.95 * 365.25 < csv.times[0] < -2.6 * 365.25
    assert 2.3 * 365.25 < csv.times[-1] < 2.6 * 365.25


@pytest.mark.parametrize("fmt", ["csv", "ecsv"])
def test_real_sample_reproduces_esa_source_update(fmt: str) -> None:
    """ESA's five parameters come from its robust AGIS-like solver (estimated excess noise,
    decay downweights); that solver on the reader's output and the standard nuisance design
    reproduces them to ~1e-9 relative.  A plain weighted least-squares fit with the formal
    errors is within one formal standard error of them (the largest difference, in ϖ, is
    0.96 σ) and has chi²/dof 1.752."""
    data = read_gaia_epoch_astrometry(SAMPLE_DIR / f"epoch_astrometry_sample.{fmt}")
    names, design = data.nuisance_design()
    assert names == ("ra_offset", "dec_offset", "parallax", "pmra", "pmdec")
    esa = np.array(ESA_PARAMETERS[fmt])

    robust, excess_noise, weight = _agis_robust_fit(design, data.w, data.sigma)
    np.testing.assert_allclose(robust, esa, rtol=1e-7, atol=1e-10)
    assert excess_noise == pytest.approx(0.063603, abs=1e-6)
    assert int(np.sum(weight < 1)) == 47 and int(np.sum(weight < 0.2)) == 0

    p, r, normal = _wls(design, data.w, data.sigma**2)
    formal = np.sqrt(np.diag(np.linalg.inv(normal)))
    assert np.all(np.abs(p - esa) < formal)
    assert not np.allclose(p, esa, rtol=1e-3)  # not the same estimator
    chi2_dof = float(np.sum((r / data.sigma) ** 2)) / (len(data) - 5)
    assert chi2_dof == pytest.approx(1.7516, abs=1e-4)


# ------------------------------------------------------------- scan angles in radians
def _sample_csv_in_radians(path: Path) -> Path:
    """The real CSV sample with every scan_pos_angle converted to radians (no unit: CSV)."""
    with SAMPLE_CSV.open(newline="") as fh:
        records = list(csv.reader(fh))
    j = records[0].index("scan_pos_angle")
    for rec in records[1:]:
        inner = rec[j].strip()[1:-1]
        values = [math.radians(float(v)) if v.strip() != "NaN" else NAN
                  for v in inner.split(",") if v.strip()]
        rec[j] = "(" + ", ".join(map(_text, values)) + ")"
    with path.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(records)
    return path


def _sample_ecsv_with_scan_angle(path: Path, unit: str | None, radians: bool) -> Path:
    """The real ECSV sample, edited as text: scan_pos_angle's header unit replaced
    (``None``: no unit line), its values in radians if ``radians``."""
    lines = SAMPLE_ECSV.read_text().splitlines()
    k = lines.index("# - name: scan_pos_angle") + 1
    assert lines[k] == "#   unit: deg"
    lines[k:k + 1] = [] if unit is None else [f"#   unit: {unit}"]
    body = [n for n, line in enumerate(lines) if not line.startswith("#")]
    j = lines[body[0]].split(" ").index("scan_pos_angle")
    for n in body[1:] if radians else []:
        cells = lines[n].split(" ")
        cells[j] = "[" + ",".join(v if v in ("NaN", "null") else repr(math.radians(float(v)))
                                  for v in cells[j][1:-1].split(",")) + "]"
        lines[n] = " ".join(cells)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_scan_angles_in_degrees_without_unit_are_accepted() -> None:
    """The real CSV has no units and angles from -166.7 to 178.3 deg."""
    data = read_gaia_epoch_astrometry(SAMPLE_CSV)
    assert np.degrees(data.scan_angle).min() == pytest.approx(-166.654, abs=1e-3)
    assert np.degrees(data.scan_angle).max() == pytest.approx(178.260, abs=1e-3)


def test_scan_angles_in_radians_without_unit_are_refused(tmp_path: Path) -> None:
    err = _raises(_sample_csv_in_radians(tmp_path / "rad.csv"), "only radians explain",
                  column="scan_pos_angle")
    msg = str(err)
    assert "rad.csv" in msg and "672 used values" in msg and "77 transits" in msg
    assert "[-2.90866, 3.11123]" in msg and "spread over 6.02" in msg
    assert "unit: rad" in msg and "convert" in msg
    ecsv = _sample_ecsv_with_scan_angle(tmp_path / "rad.ecsv", None, radians=True)
    assert "unit: deg" not in ecsv.read_text()
    _raises(ecsv, "only radians explain", column="scan_pos_angle")


def test_scan_angles_with_unit_rad_are_converted(tmp_path: Path) -> None:
    deg = read_gaia_epoch_astrometry(SAMPLE_ECSV)
    rad = read_gaia_epoch_astrometry(
        _sample_ecsv_with_scan_angle(tmp_path / "rad.ecsv", "rad", radians=True))
    np.testing.assert_allclose(rad.scan_angle, deg.scan_angle, rtol=1e-14)
    np.testing.assert_array_equal(rad.w, deg.w)
    nounit = read_gaia_epoch_astrometry(
        _sample_ecsv_with_scan_angle(tmp_path / "deg.ecsv", None, radians=False))
    np.testing.assert_array_equal(nounit.scan_angle, deg.scan_angle)


def test_few_transits_or_a_narrow_spread_are_read_as_degrees(tmp_path: Path) -> None:
    """Values within +-2 pi are refused only from >= 8 transits spread over >= 1."""
    def transits(angles: list[float]) -> list[tuple[Any, ...]]:
        return [(SRC_A, [_tcb(10.0 * k, 0)], [0.1], [0.1], [a], [True], [True], 0.5, 0)
                for k, a in enumerate(angles)]

    seven = [0.5, -2.0, 3.0, 1.0, 6.2, -0.3, 2.5]
    assert len(read_gaia_epoch_astrometry(write_csv(tmp_path / "a.csv", transits(seven)))) == 7
    narrow = [4.0 + 0.1 * k for k in range(9)]  # spread 0.8
    assert len(read_gaia_epoch_astrometry(write_csv(tmp_path / "b.csv", transits(narrow)))) == 9
    _raises(write_csv(tmp_path / "c.csv", transits([*seven, 0.0])), "only radians explain",
            column="scan_pos_angle")
    wide = [*seven, 7.0]  # one value beyond 2 pi: degrees
    assert len(read_gaia_epoch_astrometry(write_csv(tmp_path / "d.csv", transits(wide)))) == 8


# --------------------------------------------------------------- truncated and ragged rows
def _line_starts(data: bytes) -> list[int]:
    """Byte offset of each line (index 0 = line 1)."""
    return [0] + [i + 1 for i, b in enumerate(data) if b == ord("\n")]


def _cut(src: Path, dst: Path, offset: int) -> Path:
    dst.write_bytes(src.read_bytes()[:offset])
    return dst


def _used_in_first_rows(n: int) -> int:
    """Used CCD values of the sample's first ``n`` transits (by astropy, whole file)."""
    t = Table.read(SAMPLE_CSV, format="ascii.csv")
    return sum(cell.count("true") for cell in t["used_by_agis_al"][:n])


@pytest.mark.parametrize(("where", "line", "match"), [
    ("mid-array", 42, r"table row 40, starting at line 42, is cut short"),
    ("mid-number", 42,
     r"expected 14 fields in table row 40, as in the header \(line 1\); got 2, fewer"),
    ("after-a-field", 42, r"expected 14 fields in table row 40, .*; got 3, fewer"),
])
def test_csv_cut_inside_a_row_names_the_line(tmp_path: Path, where: str, line: int,
                                             match: str) -> None:
    """astropy drops a row cut inside a quoted array (40 rows) and fills one cut in a number
    with masked cells; either must be an error naming the line (header = line 1)."""
    data = SAMPLE_CSV.read_bytes()
    start = _line_starts(data)[line - 1]
    offset = {"mid-array": data.index(b'"(', start + 30) + 40,  # inside centroid_pos_al
              "mid-number": start + 5,  # "1,102" of obs_time_bary_corr 102...
              "after-a-field": data.index(b",", start + 2) + 1}[where]  # "1,102…,"
    path = _cut(SAMPLE_CSV, tmp_path / "cut.csv", offset)
    err = _raises(path, match)
    assert err.line == line
    assert "truncated" in str(err)


def test_csv_short_row_inside_the_file_names_its_line(tmp_path: Path) -> None:
    lines = SAMPLE_CSV.read_text().splitlines(keepends=True)
    lines[11] = lines[11].rsplit(",", 1)[0] + "\n"  # table row 10 loses its last field
    path = tmp_path / "short.csv"
    path.write_text("".join(lines))
    err = _raises(path, r"expected 14 fields in table row 10, .*; got 13, fewer")
    assert err.line == 12
    lines[11] = lines[11].rstrip("\n") + ",1.0,2.0\n"  # now one field too many
    path.write_text("".join(lines))
    assert _raises(path, r"got 15, more than the header").line == 12


def test_csv_cut_at_the_end_of_a_row_is_a_complete_file(tmp_path: Path) -> None:
    data = SAMPLE_CSV.read_bytes()
    end = _line_starts(data)[42]  # just after line 42's line break: 41 transits
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = read_gaia_epoch_astrometry(_cut(SAMPLE_CSV, tmp_path / "a.csv", end))
    assert len(got) == _used_in_first_rows(41)
    with pytest.warns(UserWarning, match=r"last line \(42, table row 40\) has no line break"):
        got = read_gaia_epoch_astrometry(_cut(SAMPLE_CSV, tmp_path / "b.csv", end - 1))
    assert len(got) == _used_in_first_rows(41)


def test_ecsv_cut_inside_a_row_names_the_line(tmp_path: Path) -> None:
    data = SAMPLE_ECSV.read_bytes()
    starts = _line_starts(data)
    header = next(n for n, s in enumerate(starts) if data[s:s + 1] != b"#")  # 0-based
    start = starts[header + 41]  # table row 40
    err = _raises(_cut(SAMPLE_ECSV, tmp_path / "cut.ecsv", start + 5),
                  r"expected 14 fields in table row 40, .*; got 2, fewer")
    assert err.line == header + 42
    got = read_gaia_epoch_astrometry(_cut(SAMPLE_ECSV, tmp_path / "end.ecsv",
                                          starts[header + 42]))
    assert len(got) == _used_in_first_rows(41)
