"""Observatory table: generated JSON, tempo2 lookup precedence, special sites, errors."""

import importlib.util
import json
import pathlib

import numpy as np
import pytest

from conftest import DATA
from jaxtiming.errors import JaxtimingError
from jaxtiming.io.observatory import SiteTable, UnknownSiteError, get_site, load_sites, read_tempo2_tables

OBS = DATA / "observatory"
ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGED = ROOT / "jaxtiming" / "data" / "observatories.json"


def _tool():
    spec = importlib.util.spec_from_file_location("make_obs",
                                                  ROOT / "tools" / "make_observatories.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(autouse=True)
def _no_env(monkeypatch):
    monkeypatch.delenv("JAXTIMING_OBS_DIR", raising=False)


def test_packaged_json_is_current(shared_data):
    """The committed JSON is exactly what the generator makes from tempo2's tables."""
    doc = _tool().build(OBS)
    packaged = json.loads(PACKAGED.read_text())
    assert packaged["sites"] == doc["sites"]
    assert packaged["provenance"]["inputs"] == doc["provenance"]["inputs"]
    assert "observatories.dat" in packaged["provenance"]["source"]


def test_packaged_table_needs_no_shared_files():
    table = load_sites()
    assert "observatories.json" in table.source
    assert len(table) > 100


@pytest.mark.parametrize("word, code", [
    ("7", "pks"), ("pks", "pks"), ("PARKES", "pks"), ("parkes", "pks"), ("Parkes", "pks"),
    ("3", "ao"), ("ao", "ao"), ("arecibo", "ao"), ("1", "gbt"), ("gb", "gbt"), ("GBT", "gbt"),
    ("8", "jb"), ("4", "hob"), ("hobart", "hob"), ("m", "meerkat"), ("lapalma", "lapalma"),
    ("z", "srt"), ("srt", "srt"),      # '#' in the aliases file starts a comment here
    ("i", "wsrt"),                     # aliases win over oldcodes.dat's code 'i'
    ("k", "tabley"),                   # first aliases line wins ('knockin k' is later)
    ("aoutc", "aoutc"), ("jb42", "jb42"),
])
def test_lookup_follows_tempo2(word, code):
    assert get_site(word).code == code


def test_first_row_wins_for_duplicate_codes_and_names():
    assert get_site("NS").name == "NANSHAN"
    assert get_site("UAO").name == "UAO"                      # reachable by its name
    assert get_site("la_palma").code == "lap"                 # first LA_PALMA row
    assert get_site("arecibo").itrf_m.tolist() == [2390487.080, -5564731.357, 1994720.633]


def test_positions_are_tempo2_itrf_metres():
    np.testing.assert_array_equal(get_site("pks").itrf_m, [-4554231.5, 2816759.1, -3454036.3])
    np.testing.assert_array_equal(get_site("gbt").itrf_m, [882589.289, -4924872.368, 3943729.418])
    assert get_site("pks").kind == "ground"
    with pytest.raises(ValueError):
        get_site("pks").itrf_m[0] = 0.0  # read-only


@pytest.mark.parametrize("word", ["@", "bat", "ssb", "bary", "BARYCENTER", "barycentre"])
def test_barycentre(word):
    s = get_site(word)
    assert (s.code, s.kind, s.itrf_m) == ("@", "barycentre", None)


@pytest.mark.parametrize("word", ["coe", "COE", "geo", "geocenter", "0", "o"])
def test_geocentre(word):
    s = get_site(word)
    assert (s.code, s.kind) == ("coe", "geocentre")
    np.testing.assert_array_equal(s.itrf_m, [0.0, 0.0, 0.0])


def test_unknown_site_error():
    with pytest.raises(UnknownSiteError) as exc:
        get_site("nowhere")
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, KeyError)
    assert isinstance(exc.value, JaxtimingError)
    msg = str(exc.value)
    assert "'nowhere'" in msg and "observatory table" in msg and "aliases" in msg
    with pytest.raises(UnknownSiteError):
        get_site("STL_BAT")  # tempo2 satellite pseudo-site: not supported


def test_every_row_resolves_to_a_row_with_its_code(shared_data):
    """Codes that no alias shadows resolve to the first row carrying them."""
    rows = [ln.split() for ln in (OBS / "observatories.dat").read_text().splitlines()
            if ln.strip() and not ln.startswith("#")]
    aliased = {w.lower() for ln in (OBS / "aliases").read_text().splitlines()
               if not ln.startswith("#") for w in ln.split("#")[0].split()[1:]}
    first = {}
    for r in rows:
        first.setdefault(r[4].lower(), r)
    for code, r in first.items():
        if code in aliased or code in ("coe", "stl_bat"):
            continue
        s = get_site(code)
        assert s.code.lower() == code
        np.testing.assert_array_equal(s.itrf_m, [float(x) for x in r[:3]])


def test_load_sites_from_tempo2_folder_and_env(shared_data, monkeypatch):
    t = load_sites(OBS)
    assert t.get("7").code == "pks" and str(OBS) in t.source
    monkeypatch.setenv("JAXTIMING_OBS_DIR", str(OBS))
    assert load_sites().source == str(OBS)
    assert get_site("ao").code == "ao"


def test_custom_table_geodetic_rows_skipped(tmp_path):
    (tmp_path / "observatories.dat").write_text(
        "# test\n 1000.0 2000.0 6378000.0 MYSCOPE mys\n 380000.0 1220000.0 500.0 GEOD geod\n")
    (tmp_path / "aliases").write_text("mys q myalias # comment words\n")
    with pytest.warns(UserWarning, match="geodetic"):
        t = load_sites(tmp_path)
    assert t.get("q").code == "mys" and t.get("MYALIAS").code == "mys"
    assert "geod" not in t and "comment" not in t
    assert t.get("@").kind == "barycentre"


def test_read_tempo2_tables_reports_notes(shared_data):
    tables = read_tempo2_tables(str(OBS))
    assert any("STL_BAT" in n for n in tables["notes"])
    assert any("unreachable" in n for n in tables["notes"])
    table = SiteTable(tables["sites"], source="x")
    assert table.get("pks").name == "PARKES"
