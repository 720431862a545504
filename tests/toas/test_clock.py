"""Clock files and chains, checked against the raw numbers of the shared tempo2 files."""

import re
import warnings

import numpy as np
import pytest

from jaxtiming.errors import JaxtimingError, ParseError
from jaxtiming.toas import clock

# Interpolating the same table twice in float64 differs by rounding only.
INTERP_ATOL_S = 1e-15


@pytest.fixture
def clock_dir(shared_data):
    return shared_data / "clock"


@pytest.fixture(autouse=True)
def _no_env(monkeypatch):
    monkeypatch.delenv(clock.CLOCK_DIR_ENV, raising=False)


def raw_columns(path):
    """MJD and offset columns of a .clk file, parsed independently of jaxtiming."""
    rows = [line.split()[:2] for line in open(path) if line.strip() and not line.startswith("#")]
    a = np.array(rows, dtype=float)
    return a[:, 0], a[:, 1]


def test_clockfile_parses_header_and_rows(clock_dir):
    f = clock.ClockFile(clock_dir / "pks2gps.clk")
    assert (f.clock_from, f.clock_to, f.badness) == ("UTC(PKS)", "UTC(GPS)", 1.0)
    m, o = raw_columns(clock_dir / "pks2gps.clk")
    np.testing.assert_array_equal(f.mjd, m)
    np.testing.assert_array_equal(f.offset_s, o)
    # extra text columns (ao2gps) are ignored, as by tempo2
    g = clock.ClockFile(clock_dir / "ao2gps.clk")
    m, o = raw_columns(clock_dir / "ao2gps.clk")
    np.testing.assert_array_equal(g.offset_s, o)
    # the tabulated points themselves come back exactly
    np.testing.assert_array_equal(f.evaluate(f.mjd[1:50]), f.offset_s[1:50])


def test_site_clock_names():
    assert clock.site_clock_name("parkes") == "UTC(PKS)"
    assert clock.site_clock_name("pks") == "UTC(PKS)"
    assert clock.site_clock_name("7") == "UTC(PKS)"
    assert clock.site_clock_name("arecibo") == "UTC(AO)"
    assert clock.site_clock_name("gbt") == "UTC(GBT)"
    assert clock.site_clock_name("mk") == "UTC(MK)"  # tempo2's default UTC(<code>)


def test_parkes_chain_follows_header_names(clock_dir):
    chain = clock.clock_chain("parkes", "TT(BIPM2015)", clock_dir)
    names = [f.path.split("/")[-1] for f in chain]
    assert names == ["pks2gps.clk", "gps2utc.clk", "tai2tt_bipm2015.clk"]
    assert [c.clock_from for c in chain] == ["UTC(PKS)", "UTC(GPS)", "TAI"]
    assert clock.clock_chain("pks", "TT(TAI)", clock_dir)[-1].clock_to.upper() == "UTC(USNO)"
    assert [f.path.split("/")[-1] for f in clock.clock_chain("ao", "TT(TAI)", clock_dir)] == \
        ["ao2gps.clk", "gps2utc.clk"]


@pytest.mark.parametrize("mjd", [50191.3, 52311.2, 53005.77, 55000.5, 58123.01])
def test_parkes_correction_equals_hand_interpolation(clock_dir, mjd):
    m1, o1 = raw_columns(clock_dir / "pks2gps.clk")
    m2, o2 = raw_columns(clock_dir / "gps2utc.clk")
    m3, o3 = raw_columns(clock_dir / "tai2tt_bipm2015.clk")
    expected_site = np.interp(mjd, m1, o1) + np.interp(mjd, m2, o2)
    expected_bipm = np.interp(mjd, m3, o3) - 32.184
    i = int(mjd)
    cc = clock.clock_correction_s([i], [mjd - i], "parkes", clock="TT(BIPM2015)", clock_dir=clock_dir)
    np.testing.assert_allclose(cc.site_to_utc_s, [expected_site], rtol=0, atol=INTERP_ATOL_S)
    np.testing.assert_allclose(cc.tt_bipm_s, [expected_bipm], rtol=0, atol=INTERP_ATOL_S)
    assert abs(expected_site) < 5e-6 and 1e-5 < expected_bipm < 5e-5  # sanity of magnitudes


def test_mixed_sites_and_environment_variable(clock_dir, monkeypatch):
    monkeypatch.setenv(clock.CLOCK_DIR_ENV, str(clock_dir))
    mi = np.array([53000, 53000, 53000, 53000])
    mf = np.array([0.25, 0.25, 0.25, 0.25])
    sites = np.array(["pks", "ao", "gbt", "@"])
    cc = clock.clock_correction_s(mi, mf, sites)
    for k, s in enumerate(sites[:3]):
        one = clock.clock_correction_s(mi[:1], mf[:1], s)
        assert cc.site_to_utc_s[k] == one.site_to_utc_s[0]
    assert cc.site_to_utc_s[3] == 0.0
    np.testing.assert_array_equal(cc.tt_bipm_s, 0.0)  # TT(TAI)
    assert len(set(cc.site_to_utc_s[:3])) == 3


def test_missing_clock_dir_warns_once():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        cc = clock.clock_correction_s([55000], [0.5], "pks", clock="TT(BIPM2015)")
    assert len(rec) == 1
    assert "no observatory clock correction" in str(rec[0].message)
    assert "TT(BIPM2015)" in str(rec[0].message)
    assert cc.site_to_utc_s[0] == 0.0 and cc.tt_bipm_s[0] == 0.0
    with pytest.warns(UserWarning, match="no observatory clock correction"):
        assert clock.clock_chain("pks") == []


def test_out_of_range_warns_and_clamps(clock_dir):
    f = clock.ClockFile(clock_dir / "gbt2gps.clk")
    lo, hi = f.mjd_range
    with pytest.warns(UserWarning, match=r"gbt2gps\.clk.*covers MJD 51909\.50-60448\.50"):
        v = f.evaluate([lo - 100.0, hi + 100.0])
    np.testing.assert_array_equal(v, [f.offset_s[0], f.offset_s[-1]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.evaluate([lo, 0.5 * (lo + hi), hi])  # inside: silent


def test_tt_clock_names(clock_dir):
    assert clock.resolve_tt_clock("tt(tai)") == "TT(TAI)"
    assert clock.resolve_tt_clock("TT(BIPM2013)") == "TT(BIPM2013)"
    # the newest tai2tt_bipmYYYY.clk in the folder, read off the file names (the shared folder
    # gains realisations over time: BIPM2015 once, BIPM2025 now)
    newest = max(int(m.group(1)) for f in clock_dir.glob("tai2tt_bipm*.clk")
                 if (m := re.fullmatch(r"tai2tt_bipm(\d{4})\.clk", f.name)))
    with pytest.warns(UserWarning, match=f"newest available, TT\\(BIPM{newest}\\)"):
        assert clock.resolve_tt_clock("TT(BIPM)", clock_dir) == f"TT(BIPM{newest})"
    with pytest.raises(JaxtimingError, match="unknown clock"):
        clock.resolve_tt_clock("TT(GPS)")
    with pytest.raises(ValueError):
        clock.clock_correction_s([55000], [0.0], "pks", clock="UTC(NIST)", clock_dir=clock_dir)
    np.testing.assert_array_equal(
        clock.tt_bipm_correction_s([55000], [0.0], clock="TT(TAI)"), [0.0])


def test_reversed_link_and_parse_errors(tmp_path):
    # a file written "backwards" (UTC -> site) is used with the sign flipped
    (tmp_path / "utc2xyz.clk").write_text("# UTC UTC(XYZ) \n# comment\n50000 1e-6 extra words\n"
                                          "# another comment\n50010 3e-6\n")
    chain = clock.clock_chain("xyz", "TT(TAI)", tmp_path)
    assert len(chain) == 1 and chain[0].clock_from == "UTC(XYZ)"
    cc = clock.clock_correction_s([50005], [0.0], "xyz", clock_dir=tmp_path)
    np.testing.assert_allclose(cc.site_to_utc_s, [-2e-6], rtol=0, atol=INTERP_ATOL_S)
    with pytest.warns(UserWarning, match="no clock chain from UTC\\(QQQ\\)"):
        cc = clock.clock_correction_s([50005], [0.0], "qqq", clock_dir=tmp_path)
    assert cc.site_to_utc_s[0] == 0.0
    bad = tmp_path / "bad.clk"
    bad.write_text("# A B\n50000 1e-6\nfifty 2e-6\n")
    with pytest.raises(ParseError, match=r"bad\.clk:3:"):
        clock.ClockFile(bad)
    nohead = tmp_path / "nohead.clk"
    nohead.write_text("50000 1e-6\n")
    with pytest.raises(ParseError, match=r"nohead\.clk:1:"):
        clock.ClockFile(nohead)


def test_missing_directory_is_an_error(tmp_path):
    with pytest.raises(JaxtimingError, match="does not exist"):
        clock.clock_chain("pks", "TT(TAI)", tmp_path / "nope")


def test_astropy_leap_seconds_match_utc2tai_file(clock_dir):
    """UTC -> TAI is left to astropy/ERFA; cross-check it against tempo2's utc2tai.clk."""
    from astropy.time import Time

    import jaxtiming.toas.barycentre  # noqa: F401  (sets astropy offline)

    m, o = raw_columns(clock_dir / "utc2tai.clk")
    mjd = np.array([41500.3, 45000.5, 50000.5, 50630.2, 53736.7, 57000.5, 57754.1, 60500.5])
    t = Time(mjd, format="mjd", scale="utc")
    tai_utc = ((t.tai.jd1 - t.jd1) + (t.tai.jd2 - t.jd2)) * 86400.0
    np.testing.assert_allclose(tai_utc, np.interp(mjd, m, o), rtol=0, atol=1e-8)
