"""Data files: round trips, units and one test per kind of malformed file."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import bayesmap as bm
from bayesmap.data import files as io
from bayesmap.data.files import DataFileError

HAVE_ASTROPY = importlib.util.find_spec("astropy") is not None


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def _write(tmp_path: Path, text: str, name: str = "data.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _raises(path: Path, line: int | None, column: str | None, match: str,
            reader=io.read_astrometry):
    with pytest.raises(DataFileError, match=match) as info:
        reader(path)
    msg = str(info.value)
    assert str(path) in msg
    if line is not None:
        assert f"line {line}" in msg and info.value.line == line
    if column is not None:
        assert f"column {column!r}" in msg and info.value.column == column
    assert isinstance(info.value, ValueError)
    return info.value


GOOD = """# a comment
time,x,y,sigma
0.0,0.01,-0.02,0.001

# another comment
0.5,0.02,0.00,0.001
1.0,-0.01,0.03,0.002
"""


# ------------------------------------------------------------------ reading
def test_read_astrometry_with_comments_and_blank_lines(tmp_path: Path) -> None:
    d = io.read_astrometry(_write(tmp_path, GOOD))
    np.testing.assert_array_equal(d.times, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(d.x, [0.01, 0.02, -0.01])
    np.testing.assert_array_equal(d.y, [-0.02, 0.0, 0.03])
    np.testing.assert_array_equal(d.sigma, [0.001, 0.001, 0.002])
    np.testing.assert_array_equal(d.sigma_y, d.sigma)


def test_read_astrometry_separate_sigmas_extra_columns_any_case(tmp_path: Path) -> None:
    p = _write(tmp_path, "Time, X, Y, Sigma_X, Sigma_Y, note\n0,1,2,0.1,0.2,7\n1,3,4,0.3,0.4,8\n")
    d = io.read_astrometry(p)
    np.testing.assert_array_equal(d.sigma, [0.1, 0.3])
    np.testing.assert_array_equal(d.sigma_y, [0.2, 0.4])


def test_read_whitespace_separated(tmp_path: Path) -> None:
    d = io.read_photometry(_write(tmp_path, "time flux sigma\n0 1.0 0.01\n1  0.98   0.01\n"))
    np.testing.assert_array_equal(d.flux, [1.0, 0.98])


def test_unit_conversion_from_microarcseconds(tmp_path: Path) -> None:
    # a star of angular radius 200 µas: 10 µas is 0.05 stellar radii
    p = _write(tmp_path, "time,x,y,sigma\n0,10,-20,2\n1,40,0,2\n")
    d = io.read_astrometry(p, angular_radius=200.0)
    np.testing.assert_allclose(d.x, [0.05, 0.2])
    np.testing.assert_allclose(d.y, [-0.1, 0.0])
    np.testing.assert_allclose(d.sigma, [0.01, 0.01])
    # and back: writing in µas reproduces the file's numbers
    out = io.write_astrometry(tmp_path / "out.csv", d, angular_radius=200.0)
    back = io.read_astrometry(out)
    np.testing.assert_allclose(back.x, [10.0, 40.0])


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, "wide"])
def test_bad_angular_radius(tmp_path: Path, bad: object) -> None:
    with pytest.raises(ValueError, match="angular_radius"):
        io.read_astrometry(_write(tmp_path, GOOD), angular_radius=bad)


# ------------------------------------------------------------------ round trips
def test_round_trip_astrometry_is_exact(tmp_path: Path, rng: np.random.Generator) -> None:
    t = np.sort(rng.uniform(0, 3, 20))
    d = bm.AstrometricData(t, rng.normal(0, 0.01, 20), rng.normal(0, 0.01, 20),
                           rng.uniform(1e-4, 1e-3, 20))
    back = io.read_astrometry(io.write_astrometry(tmp_path / "a.csv", d))
    for name in ("times", "x", "y", "sigma", "sigma_y"):
        np.testing.assert_array_equal(getattr(back, name), getattr(d, name))
    assert (tmp_path / "a.csv").read_text().splitlines()[1] == "time,x,y,sigma"


def test_round_trip_astrometry_with_separate_sigmas(tmp_path: Path,
                                                    rng: np.random.Generator) -> None:
    t = np.arange(5.0)
    d = bm.AstrometricData(t, rng.normal(size=5), rng.normal(size=5), 0.1, sigma_y=0.2)
    p = io.write_astrometry(tmp_path / "a.csv", d)
    assert "sigma_x,sigma_y" in p.read_text()
    back = io.read_astrometry(p)
    np.testing.assert_array_equal(back.sigma_y, np.full(5, 0.2))


def test_round_trip_photometry_is_exact(tmp_path: Path, rng: np.random.Generator) -> None:
    d = bm.PhotometricData(np.linspace(0, 2, 15), 1 + rng.normal(0, 1e-3, 15), 1e-3)
    back = io.read_photometry(io.write_photometry(tmp_path / "p.csv", d))
    for name in ("times", "flux", "sigma"):
        np.testing.assert_array_equal(getattr(back, name), getattr(d, name))


def test_write_rejects_wrong_type(tmp_path: Path) -> None:
    d = bm.PhotometricData([0.0, 1.0], [1.0, 1.0], 0.1)
    with pytest.raises(TypeError, match="AstrometricData"):
        io.write_astrometry(tmp_path / "a.csv", d)
    with pytest.raises(TypeError, match="PhotometricData"):
        io.write_photometry(tmp_path / "p.csv", object())


# ------------------------------------------------------------------ errors, one per kind
def test_missing_column(tmp_path: Path) -> None:
    p = _write(tmp_path, "# header next\ntime,x,sigma\n0,1,0.1\n")
    _raises(p, 2, "y", "missing column")


def test_missing_sigma(tmp_path: Path) -> None:
    _raises(_write(tmp_path, "time,x,y\n0,1,2\n"), 1, "sigma", "missing column")


def test_only_one_of_sigma_x_sigma_y(tmp_path: Path) -> None:
    _raises(_write(tmp_path, "time,x,y,sigma_x\n0,1,2,0.1\n"), 1, "sigma_y", "together")


def test_missing_photometry_column(tmp_path: Path) -> None:
    _raises(_write(tmp_path, "time,sigma\n0,0.1\n"), 1, "flux", "missing column",
            reader=io.read_photometry)


def test_non_numeric_cell(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,x,y,sigma\n0,1,2,0.1\n1,abc,2,0.1\n")
    _raises(p, 3, "x", "expected a number; got 'abc'")


def test_nan_cell(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,flux,sigma\n0,1,0.1\n1,1,0.1\n2,nan,0.1\n")
    _raises(p, 4, "flux", "finite", reader=io.read_photometry)


def test_inf_cell(tmp_path: Path) -> None:
    _raises(_write(tmp_path, "time,x,y,sigma\n0,1,inf,0.1\n"), 2, "y", "finite")


def test_empty_cell(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,x,y,sigma\n0,1,2,0.1\n1,,2,0.1\n")
    _raises(p, 3, "x", "empty cell")


def test_ragged_row_short(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,x,y,sigma\n0,1,2,0.1\n# c\n1,2,3\n")
    _raises(p, 4, "sigma", "ragged row: expected 4")


def test_ragged_row_long(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,flux,sigma\n0,1,0.1,9\n")
    _raises(p, 2, "extra field 4", "ragged row", reader=io.read_photometry)


def test_empty_file(tmp_path: Path) -> None:
    err = _raises(_write(tmp_path, ""), 1, None, "empty file")
    assert err.column is None


def test_comments_only_file(tmp_path: Path) -> None:
    _raises(_write(tmp_path, "# nothing\n# here\n"), 2, None, "empty file")


def test_header_without_rows(tmp_path: Path) -> None:
    _raises(_write(tmp_path, "time,x,y,sigma\n"), 2, None, "no data rows")


@pytest.mark.parametrize("value", ["0", "-0.1"])
def test_non_positive_sigma(tmp_path: Path, value: str) -> None:
    p = _write(tmp_path, f"time,x,y,sigma\n0,1,2,0.1\n1,1,2,{value}\n")
    _raises(p, 3, "sigma", "sigma > 0")


def test_non_positive_sigma_y(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,x,y,sigma_x,sigma_y\n0,1,2,0.1,-1\n")
    _raises(p, 2, "sigma_y", "sigma > 0")


def test_duplicate_column(tmp_path: Path) -> None:
    _raises(_write(tmp_path, "time,x,x,y,sigma\n0,1,1,2,0.1\n"), 1, "x", "duplicate")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        io.read_photometry(tmp_path / "nope.csv")


# ------------------------------------------------------------------ ECSV (optional astropy)
@pytest.mark.skipif(HAVE_ASTROPY, reason="astropy is installed")
def test_ecsv_without_astropy_says_how_to_install(tmp_path: Path) -> None:
    p = _write(tmp_path, "# %ECSV 1.0\ntime flux sigma\n0 1 0.1\n", "d.ecsv")
    with pytest.raises(ImportError, match="pip install astropy"):
        io.read_photometry(p)
    with pytest.raises(ImportError, match="pip install astropy"):
        io.write_photometry(tmp_path / "w.ecsv", bm.PhotometricData([0.0], [1.0], 0.1))


@pytest.mark.skipif(not HAVE_ASTROPY, reason="astropy not installed")
def test_ecsv_round_trip(tmp_path: Path, rng: np.random.Generator) -> None:
    d = bm.AstrometricData(np.arange(6.0), rng.normal(size=6), rng.normal(size=6), 0.1)
    back = io.read_astrometry(io.write_astrometry(tmp_path / "a.ecsv", d))
    np.testing.assert_array_equal(back.x, d.x)


# ------------------------------------------------------------------ bytes that are not UTF-8 text
def _write_bytes(tmp_path: Path, data: bytes, name: str = "data.csv") -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


READERS = [io.read_astrometry, io.read_photometry]
SUFFIXES = ["data.csv", "data.ecsv"]  # the ECSV path checks the bytes before it needs astropy


@pytest.mark.parametrize("name", SUFFIXES)
@pytest.mark.parametrize("reader", READERS)
def test_latin1_byte_names_its_line(tmp_path: Path, name: str, reader) -> None:
    data = b"# caf\xc3\xa9 is UTF-8 here\ntime,x,y,flux,sigma\n0,1,2,1,0.1\n1,1,2,1,0.1 # caf\xe9\n"
    err = _raises(_write_bytes(tmp_path, data, name), 4, None, "not valid UTF-8", reader=reader)
    assert "0xe9" in str(err) and "Latin-1" in str(err)


@pytest.mark.parametrize("newline", [b"\n", b"\r\n", b"\r"])
def test_line_of_a_bad_byte_counts_every_line_ending(tmp_path: Path, newline: bytes) -> None:
    lines = [b"time,flux,sigma", b"0,1,0.1", b"", b"# comment", b"1,0.99\xff,0.1", b"2,1,0.1"]
    _raises(_write_bytes(tmp_path, newline.join(lines) + newline), 5, None, "UTF-8",
            reader=io.read_photometry)


def test_bad_byte_after_a_utf8_bom_names_its_line(tmp_path: Path) -> None:
    data = b"\xef\xbb\xbftime,flux,sigma\n0,1,0.1\n1,\xe9,0.1\n"
    _raises(_write_bytes(tmp_path, data), 3, None, "UTF-8", reader=io.read_photometry)


def test_utf8_bom_still_reads(tmp_path: Path) -> None:
    d = io.read_astrometry(_write_bytes(tmp_path, b"\xef\xbb\xbf" + GOOD.encode()))
    np.testing.assert_array_equal(d.times, [0.0, 0.5, 1.0])


def test_non_ascii_utf8_comments_still_read(tmp_path: Path) -> None:
    text = "# σ in µas, star of radius 200 µas — naïve café\ntime,x,y,sigma\n0,10,-20,2\n"
    d = io.read_astrometry(_write_bytes(tmp_path, text.encode("utf-8")), angular_radius=200.0)
    np.testing.assert_allclose(d.x, [0.05])


@pytest.mark.parametrize("name", SUFFIXES)
def test_nul_bytes_look_binary(tmp_path: Path, name: str) -> None:
    data = b"time,flux,sigma\n0,1,0.1\n\n1,1\x00\x00\x00,0.1\n"
    _raises(_write_bytes(tmp_path, data, name), 4, None, "looks like a binary file",
            reader=io.read_photometry)


def test_high_bytes_without_nul_look_binary(tmp_path: Path) -> None:
    data = b"time,flux,sigma\n" + bytes(range(0x80, 0x100)) * 8
    err = _raises(_write_bytes(tmp_path, data), 2, None, "looks like a binary file",
                  reader=io.read_photometry)
    assert "0x80" in str(err)


@pytest.mark.parametrize("drop_nul", [False, True])
def test_random_bytes_look_binary(tmp_path: Path, rng: np.random.Generator, drop_nul: bool) -> None:
    data = rng.bytes(5000)
    if drop_nul:
        data = data.replace(b"\x00", b"")
    with pytest.raises(DataFileError, match="looks like a binary file") as info:
        io.read_astrometry(_write_bytes(tmp_path, data))
    assert str(tmp_path) in str(info.value)
    assert isinstance(info.value.line, int) and f"line {info.value.line}:" in str(info.value)


@pytest.mark.parametrize("bom", [b"\xff\xfe", b"\xfe\xff"])
def test_utf16_is_refused_with_advice(tmp_path: Path, bom: bytes) -> None:
    enc = "utf-16-le" if bom == b"\xff\xfe" else "utf-16-be"
    p = _write_bytes(tmp_path, bom + "time,flux,sigma\n0,1,0.1\n".encode(enc))
    _raises(p, 1, None, "got UTF-16 text.*save the file as UTF-8", reader=io.read_photometry)


def _gzip(b: bytes) -> bytes:
    import gzip
    return gzip.compress(b)


def _bz2(b: bytes) -> bytes:
    import bz2
    return bz2.compress(b)


def _xz(b: bytes) -> bytes:
    import lzma
    return lzma.compress(b)


def _zip(b: bytes) -> bytes:
    import io as pyio
    import zipfile
    buf = pyio.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("data.csv", b)
    return buf.getvalue()


@pytest.mark.parametrize(("compress", "kind"),
                         [(_gzip, "gzip"), (_bz2, "bzip2"), (_xz, "xz"), (_zip, "zip")])
@pytest.mark.parametrize("name", ["data.csv", "data.csv.gz", "data.ecsv"])
def test_compressed_file_says_decompress_first(tmp_path: Path, compress, kind: str,
                                               name: str) -> None:
    p = _write_bytes(tmp_path, compress(GOOD.encode()), name)
    err = _raises(p, 1, None, f"{kind}-compressed file")
    assert "decompress it first" in str(err)


def test_text_starting_like_bzip2_is_still_text(tmp_path: Path) -> None:
    # "BZh" alone is not the bzip2 magic: a header naming a column BZh9 is fine
    d = io.read_photometry(_write(tmp_path, "BZh9,time,flux,sigma\n1,0,1,0.1\n"))
    np.testing.assert_array_equal(d.flux, [1.0])


# ------------------------------------------------------------------ noise scale
# (bayesmap.data.channels.SIGMA_MIN/MAX)
@pytest.mark.parametrize("value", ["1e-13", "1e-200", "1e101"])
def test_sigma_out_of_range_names_line(tmp_path: Path, value: str) -> None:
    p = _write(tmp_path, f"time,x,y,sigma_x,sigma_y\n0,1,2,0.1,0.1\n1,1,2,0.1,{value}\n")
    err = _raises(p, 3, "sigma_y", r"sigma in \[1e-12, 1e\+100\]")
    assert repr(float(value)) in str(err) and "rescale" in str(err)


def test_sigma_out_of_range_after_angular_radius(tmp_path: Path) -> None:
    # 1 µas errors on a star given as 1e13 µas across: 1e-13 stellar radii
    p = _write(tmp_path, "time,x,y,sigma\n0,1,2,1\n")
    with pytest.raises(DataFileError, match="angular_radius=1e\\+13") as info:
        io.read_astrometry(p, angular_radius=1e13)
    assert info.value.line == 2 and info.value.column == "sigma"


def test_value_too_significant_names_line(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,flux,sigma\n0,1,0.1\n1,1e300,1e-10\n")
    err = _raises(p, 3, "flux", "chi\\^2", reader=io.read_photometry)
    assert "1e+100" in str(err)
