"""jaxtiming's cached copy of astropy's bundled IERS table (:mod:`jaxtiming.toas.iers_table`) is
astropy's own table, column for column, and gives the same polar motion and UT1 − UTC."""

import hashlib
import os
import subprocess
import sys

import astropy.units as u
import numpy as np
import pytest
from astropy.table import MaskedColumn
from astropy.utils import iers

from jaxtiming.toas import iers_table as it


@pytest.fixture(scope="module")
def astropy_table():
    """The table as astropy reads it from the bundled files (what ``IERS_Auto.open`` does)."""
    iers.conf.auto_download = False
    return iers.IERS_Auto.read()


def _same_column(a, b):
    assert type(a) is type(b)
    if isinstance(a, u.Quantity):
        assert a.unit == b.unit
        assert np.array_equal(a.value, b.value, equal_nan=True)
    elif isinstance(a, MaskedColumn):
        assert np.array_equal(a.mask, b.mask)
        assert np.array_equal(a.data.data, b.data.data)
    else:
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_the_kept_table_is_astropys(astropy_table, tmp_path):
    path = tmp_path / "iers.npz"
    np.savez(path, **it._columns_to_arrays(astropy_table))
    with np.load(path, allow_pickle=False) as z:
        kept = it._table_from_arrays(z)
    assert type(kept) is type(astropy_table)
    assert kept.colnames == astropy_table.colnames
    for name in astropy_table.colnames:
        _same_column(kept[name], astropy_table[name])
    assert kept.meta == astropy_table.meta
    # what barycentring asks of it: polar motion and UT1 − UTC, inside the table and past its ends
    mjd = astropy_table["MJD"].value
    rng = np.random.default_rng(1)
    jd = np.concatenate([rng.uniform(mjd[0] - 400, mjd[-1] + 400, 2000), mjd[::97] + 0.25]) + 2400000.5
    for f in ("pm_xy", "ut1_utc"):
        a = getattr(astropy_table, f)(jd, 0.0, return_status=True)
        b = getattr(kept, f)(jd, 0.0, return_status=True)
        for x, y in zip(np.atleast_1d(a), np.atleast_1d(b)):
            assert np.array_equal(np.asarray(x), np.asarray(y))


def test_a_process_reads_the_cached_table(astropy_table, tmp_path):
    """A first process stores the table, and a second one is given it and sees astropy's values."""
    code = ("import hashlib\n"
            "from astropy.utils import iers\n"
            "from jaxtiming.toas.iers_table import prime_iers_table, iers_cache_path\n"
            "iers.conf.auto_download = False\n"
            "prime_iers_table()\n"
            "t = iers.IERS_Auto.iers_table\n"
            "print(iers_cache_path().exists(), *(hashlib.sha256(t[c].value.tobytes()).hexdigest()\n"
            "      for c in ('MJD', 'PM_x', 'PM_y', 'UT1_UTC')))\n")
    want = ["True"] + [hashlib.sha256(astropy_table[c].value.tobytes()).hexdigest()
                       for c in ("MJD", "PM_x", "PM_y", "UT1_UTC")]
    env = {**os.environ, "JAXTIMING_CACHE": str(tmp_path)}

    def run():
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        return r.stdout.split()

    assert run() == want            # read from astropy's files, then stored
    (cached,) = tmp_path.glob("iers-auto-*.npz")
    assert run() == want            # given from the cache


def test_a_damaged_cache_file_is_read_again_and_replaced(astropy_table, tmp_path, monkeypatch):
    monkeypatch.setenv("JAXTIMING_CACHE", str(tmp_path))
    monkeypatch.setattr(iers.conf, "auto_download", False)
    monkeypatch.setattr(iers.IERS_Auto, "iers_table", None)
    path = it.iers_cache_path()
    path.write_bytes(b"not an npz file")
    it.prime_iers_table()
    assert np.array_equal(iers.IERS_Auto.iers_table["PM_x"].value, astropy_table["PM_x"].value)
    with np.load(path, allow_pickle=False) as z:
        assert np.array_equal(it._table_from_arrays(z)["UT1_UTC"].value, astropy_table["UT1_UTC"].value)


def test_nothing_is_cached_where_astropy_would_not_read_the_bundled_files(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXTIMING_CACHE", str(tmp_path))
    monkeypatch.setattr(iers.conf, "auto_download", False)
    assert it.iers_cache_path() is not None
    monkeypatch.setattr(iers.conf, "auto_download", True)
    assert it.iers_cache_path() is None
    monkeypatch.setattr(iers.conf, "auto_download", False)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "finals2000A.all").write_text("")
    assert it.iers_cache_path() is None
