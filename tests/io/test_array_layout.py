"""``--array DIR``: the flat layout and a release's own (``DIR/par/`` + ``DIR/tim/``), several par
files of one pulsar (the rule, ``par_suffix``, the one-line report), and the NANOGrav 12.5-year
folders as published (pairing only: no TOA is read)."""

import os
import warnings

import pytest

from conftest import DATA
from jaxtiming.errors import ParseError
from jaxtiming.io.array_spec import (
    ParChoiceWarning,
    is_tempo2_alternate,
    pair_files,
    pair_release,
    read_array_spec,
)

NG12 = DATA / "NANOGrav_12yv4"


def _touch(d, *names):
    for n in names:
        (d / n).parent.mkdir(parents=True, exist_ok=True)
        (d / n).write_text("x\n")
    return d


def _quiet_pairs(d, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # no choice made: no warning at all
        return pair_files(d, **kw)


def test_flat_and_release_layouts_pair_alike(tmp_path):
    names = ["A_NG.gls.par", "A_NG.tim", "B_NG.wb.gls.par", "B_NG.wb.tim", "C.par", "C.tim"]
    flat = _touch(tmp_path / "flat", *names)
    rel = _touch(tmp_path / "rel", *(("par/" if n.endswith(".par") else "tim/") + n for n in names))
    a, b = pair_release(flat), pair_release(rel)
    assert (a.layout, b.layout) == ("flat", "par/tim")
    assert [(s, p.name, t.name) for s, p, t in a.pairs] == [(s, p.name, t.name) for s, p, t in b.pairs] == [
        ("A_NG", "A_NG.gls.par", "A_NG.tim"), ("B_NG", "B_NG.wb.gls.par", "B_NG.wb.tim"), ("C", "C.par", "C.tim")]
    assert all(p.parent.name == "par" and t.parent.name == "tim" for _, p, t in b.pairs)
    assert a.report() is None and b.report() is None
    assert _quiet_pairs(rel) == list(b.pairs)
    assert read_array_spec(rel) == [(str(p), str(t)) for _, p, t in b.pairs]


def test_several_par_files_take_the_tempo_one_and_say_so(tmp_path):
    d = _touch(tmp_path, "par/X_NG.gls.par", "par/X_NG.gls.t2.par", "par/Y_NG.gls.par",
               "tim/X_NG.tim", "tim/Y_NG.tim")
    with pytest.warns(ParChoiceWarning) as rec:
        rows = pair_files(d)
    assert [(s, p.name) for s, p, _ in rows] == [("X_NG", "X_NG.gls.par"), ("Y_NG", "Y_NG.gls.par")]
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "\n" not in msg and msg.startswith(str(d))
    assert "1 pulsar with several par files" in msg and "X_NG.gls.par (not X_NG.gls.t2.par)" in msg
    assert "Y_NG" not in msg and "--par-suffix" in msg
    assert pair_release(d).alternates == {"X_NG": (d / "par" / "X_NG.gls.t2.par",)}


def test_par_suffix_chooses_another(tmp_path):
    d = _touch(tmp_path, "par/X_NG.gls.par", "par/X_NG.gls.t2.par", "par/Y_NG.wb.gls.par",
               "par/Y_NG.wb.gls.t2.par", "par/Z_NG.gls.par", "tim/X_NG.tim", "tim/Y_NG.wb.tim", "tim/Z_NG.tim")
    got = pair_release(d, par_suffix=".gls.t2.par")
    # the suffix follows the tim file's name (Y_NG.wb.tim → Y_NG.wb.gls.t2.par); Z has one par file
    assert [p.name for _, p, _ in got.pairs] == ["X_NG.gls.t2.par", "Y_NG.wb.gls.t2.par", "Z_NG.gls.par"]
    msg = got.report()
    assert "2 pulsars with several par files" in msg and "par_suffix .gls.t2.par" in msg
    assert "X_NG.gls.t2.par (not X_NG.gls.par)" in msg and "Y_NG.wb.gls.t2.par (not Y_NG.wb.gls.par)" in msg
    assert [p.name for _, p, _ in pair_release(d, par_suffix=".gls.par").pairs] == [
        "X_NG.gls.par", "Y_NG.wb.gls.par", "Z_NG.gls.par"]
    with pytest.raises(ParseError, match=r"par_suffix \.gls\.t3\.par: no par file par/\*\.gls\.t3\.par"):
        pair_release(d, par_suffix=".gls.t3.par")
    for bad in ("gls.t2.par", ".gls.t2", "../x.par", ".par"):
        with pytest.raises(ParseError, match="par_suffix must be a file-name ending"):
            pair_release(d, par_suffix=bad)


def test_no_rule_to_choose_is_one_error(tmp_path):
    d = _touch(tmp_path, "X.par", "X.gls.par", "X.tim")
    with pytest.raises(ParseError) as e:
        pair_release(d)
    msg = str(e.value)
    assert "\n" not in msg and "stem X has 2 par candidates and no rule to choose one" in msg
    assert "X.gls.par" in msg and "X.par" in msg and "--par-suffix" in msg
    assert [p.name for _, p, _ in pair_release(d, par_suffix=".gls.par").pairs] == ["X.gls.par"]
    assert is_tempo2_alternate("X_NG.gls.t2.par") and is_tempo2_alternate("X.T2.par")
    assert not is_tempo2_alternate("X_NG.gls.par") and not is_tempo2_alternate("t2.par")


def test_unpaired_and_ambiguous_release_folders_are_one_line(tmp_path):
    d = _touch(tmp_path / "a", "par/X.gls.par", "par/Y.gls.par", "tim/X.tim", "tim/Z.tim")
    with pytest.raises(ParseError) as e:
        pair_files(d)
    msg = str(e.value)
    assert "\n" not in msg
    assert "par/Y.gls.par has no tim file tim/Y*.tim" in msg and "tim/Z.tim has no par file par/Z*.par" in msg
    both = _touch(tmp_path / "b", "par/X.gls.par", "tim/X.tim", "X.par")
    with pytest.raises(ParseError, match="both par/ and tim/ subdirectories and par/tim files of its own"):
        pair_files(both)
    parent = tmp_path / "release"
    _touch(parent, "narrowband/par/X.gls.par", "narrowband/tim/X.tim", "wideband/par/X.wb.gls.par",
           "wideband/tim/X.wb.tim")
    with pytest.raises(ParseError, match=r"subdirectories narrowband, wideband are release folders"):
        pair_files(parent)
    half = _touch(tmp_path / "half", "par/X.gls.par")
    with pytest.raises(ParseError, match=r"it has a par/ subdirectory but no tim/"):
        pair_files(half)
    with pytest.raises(ParseError, match="par_suffix .* a directory"):
        read_array_spec(_touch(tmp_path, "x.toml") / "x.toml", par_suffix=".gls.par")


def test_nanograv_12yv4_folders_pair_as_published(shared_data):
    """The release's own layout as published: narrowband (22 pulsars) and wideband (40), every par
    file named PSR_NANOGrav_12yv4.gls.par / .wb.gls.par beside PSR_NANOGrav_12yv4.tim / .wb.tim."""
    if not (NG12 / "narrowband" / "par").is_dir():
        pytest.skip(f"NANOGrav 12.5-year release not found at {NG12}")
    for band, n, par_end, tim_end in (("narrowband", 22, ".gls.par", ".tim"), ("wideband", 40, ".wb.gls.par",
                                                                              ".wb.tim")):
        rows = _quiet_pairs(NG12 / band)
        assert len(rows) == n == len(os.listdir(NG12 / band / "par"))
        for s, p, t in rows:
            assert s.endswith("_NANOGrav_12yv4") and p.name == s + par_end and t.name == s + tim_end
            assert p.parent == NG12 / band / "par" and t.parent == NG12 / band / "tim"
    with pytest.raises(ParseError, match="narrowband, wideband are release folders"):
        pair_files(NG12)


def test_nanograv_12yv4_with_a_tempo2_alternate(shared_data, tmp_path):
    """The narrowband folder linked into a temporary one, plus a tempo2 alternate of one pulsar
    (as J1713+0747_NANOGrav_12yv4.gls.t2.par in the full release): the .gls.par is taken and the
    choice reported; ``par_suffix`` takes the alternate."""
    src = NG12 / "narrowband"
    if not (src / "par").is_dir():
        pytest.skip(f"NANOGrav 12.5-year release not found at {NG12}")
    for sub in ("par", "tim"):
        (tmp_path / sub).mkdir()
        for f in (src / sub).iterdir():
            os.symlink(f, tmp_path / sub / f.name)
    alt = tmp_path / "par" / "B1855+09_NANOGrav_12yv4.gls.t2.par"
    os.symlink(src / "par" / "B1855+09_NANOGrav_12yv4.gls.par", alt)
    with pytest.warns(ParChoiceWarning, match=r"B1855\+09_NANOGrav_12yv4\.gls\.par \(not "
                                              r"B1855\+09_NANOGrav_12yv4\.gls\.t2\.par\)"):
        rows = pair_files(tmp_path)
    assert len(rows) == 22 and rows[0][1].name == "B1855+09_NANOGrav_12yv4.gls.par"
    rows = pair_release(tmp_path, par_suffix=".gls.t2.par").pairs
    assert rows[0][1] == alt and all(p.name.endswith(".gls.par") for _, p, _ in rows[1:])
