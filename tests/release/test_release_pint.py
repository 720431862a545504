"""The whole NANOGrav 9-year release (30 pulsars) and the J1713+0747 11-yr excerpt against PINT 1.1.8.

PINT's outputs are stored in ``tests/data/pint_release/`` by ``tools/make_pint_release_reference.py``
(PINT offline, DE421, the shared tempo2 clock files); this file never runs PINT.  Both codes use
DE421: the 9-year par files name ``EPHEM DE430``, which is not installed here, so it is
substituted explicitly (``ephem="DE421"``) on both sides; the excerpt names DE421 itself.

Checks, per data set:

* pre-fit residuals: ours − PINT's, after removing the mean difference (both codes put phase
  zero at the par file's TZR TOA — PINT's ``AbsPhase``, ours ``data["tzr"]`` — so no TOA is
  folded by a whole pulse any more, but PINT evaluates its TZR TOA with its default BIPM version
  rather than the par's CLK, a constant; PINT's are stored with ``subtract_mean=False``, so no
  weighted mean was taken out on its side and an unweighted mean of the difference is all that
  is removed), ≤ 1 ns
  rms and ≤ 3 ns max.  The bound is the issue's; it leaves room for the barycentring differences
  measured earlier (< 1 ns of TDB, < 1 mm of position) and nothing else;
* design matrix (J1909-3744, J1614-2230 ELL1; B1855+09, J1640+2224 DD; B1937+21 isolated; J1713+0747
  DDK): every non-DMX column within 1e-5 of the column's largest value of PINT's analytic column
  (exact up to PINT's longdouble arithmetic; stored as float32, 6e-8 relative), PINT's columns
  computed on ``model.as_ICRS()`` so that they are RAJ/DECJ/PMRA/PMDEC like ours, against our
  relative-phase matrix (PINT's leaves out the TZR TOA's derivative, a constant row).  DDK's PX, PMRA,
  PMDEC against PINT's central finite differences instead (its analytic columns leave out the
  Kopeikin terms), within 1e-4 (the finite differences' noise floor, see ``test_design_pint.py``),
  and so are ELL1's PB, TASC, PBDOT: PINT's analytic ELL1 columns are 4.4e-4 (J1909-3744) and
  1.8e-3/4.3e-3 (J1614-2230) off PINT's own finite differences, which ours match to 1.6e-5/7e-6;
* post-fit weighted rms after one linearised WLS step on the par file's fitted parameters (the
  model re-evaluated at the fitted values, as PINT does), with the release's EFAC/EQUAD
  (``PSR_noise.txt``, :func:`jaxtiming.release.read_noise_file`), within 2 % of PINT's
  one-iteration ``WLSFitter`` (the 2 % is the issue's; measured agreement is ≲ 4e-4).

Pulsars whose binary model is not in :data:`jaxtiming.model.timing.SUPPORTED_BINARIES` are strict
xfails (none since ELL1/ELL1H/BT/DDH landed; the mark lifts itself when a model lands).  Before
the delay-order fix (the binary saw the FD and JUMP delays) B1855+09, J1640+2224, J1903+0327 and
J2145-0750 were 2.7–91 ns rms off and their FD/JUMP columns carried 2πx/PB of the binary's time
derivative; before the ecliptic KOM sign fix J1713+0747 was 489 ns rms off.  Each data set is
loaded once per session.
By default the pre-/post-fit tests run on :data:`CI_SUBSET` only (CI budget); set
``JAXTIMING_RELEASE_FULL=1`` for all 31 (measured 704 s for this file on the 2 shared cores).
"""

from __future__ import annotations

import functools
import os
import warnings
from dataclasses import replace

import numpy as np
import pytest

from conftest import DATA, TEST_DATA
from jaxtiming.fit import wls_fit

REF = TEST_DATA / "pint_release"
NG9 = DATA / "NANOGrav_9yv1"
J1713_DIR = DATA / "J1713+0747_NANOGrav_11yv0_short"
CLOCK = DATA / "clock"

#: The issue's bounds on the pre-fit residual difference (mean difference removed).
RMS_TOL_S = 1e-9
MAX_TOL_S = 3e-9
#: Design-matrix columns: fraction of the column's largest value (see the module docstring).
DESIGN_TOL = 1e-5
DESIGN_FD_TOL = 1e-4
#: Post-fit weighted rms: relative.
WRMS_RTOL = 0.02

NAMES = sorted(p.stem for p in REF.glob("*.npz"))
DESIGN = [n for n in NAMES if "design" in np.load(REF / f"{n}.npz").files]
#: The whole release adds ~1 min on 2 cores (this file with JAXTIMING_RELEASE_FULL=1 and -n 2: 59 s,
#: warm XLA cache), which the suite's CI budget (~10 min, nearly used) does not have; by default
#: the pre-/post-fit tests run on this subset (isolated, DD whose JUMPs and FD test the delay order,
#: the ecliptic DDK excerpt, two ELL1) and the design-matrix tests on all their pulsars.
#: ``JAXTIMING_RELEASE_FULL=1`` runs all 31.
CI_SUBSET = ("J1832-0836", "J1923+2515", "J1903+0327", "J1910+1256", "J1640+2224", "J1713+0747",
             "J1949+3106", "J2017+0603")
FULL = bool(os.environ.get("JAXTIMING_RELEASE_FULL"))


def _binary(name) -> str:
    return str(np.load(REF / f"{name}.npz")["binary"])


def _marks(name, test):
    """Strict xfails of data set ``name`` in ``test`` ("prefit", "design", "postfit")."""
    from jaxtiming.model.timing import SUPPORTED_BINARIES

    b = _binary(name)
    if b != "none" and b.upper() not in SUPPORTED_BINARIES:
        return [pytest.mark.xfail(strict=True, raises=ValueError,
                                  reason=f"BINARY {b} is not supported yet (SUPPORTED_BINARIES: "
                                         f"{', '.join(SUPPORTED_BINARIES)})")]
    return []


def _params(names, test):
    out = []
    for n in names:
        marks = _marks(n, test)
        if test != "design" and not FULL and n not in CI_SUBSET and not any(m.kwargs.get("raises") for m in marks):
            marks = [pytest.mark.skip(reason="whole release: set JAXTIMING_RELEASE_FULL=1 (~1 min more)")]
        out.append(pytest.param(n, marks=marks, id=n))
    return out


def _files(name):
    from jaxtiming.release import find_pairs

    if name == "J1713+0747":
        stem = "J1713+0747_NANOGrav_11yv0_short"
        from jaxtiming.release import PulsarFiles

        return PulsarFiles(stem=stem, par=J1713_DIR / f"{stem}.gls.par", tim=J1713_DIR / f"{stem}.tim")
    return next(f for f in find_pairs(NG9, noise_dir=NG9) if f.stem.split("_")[0] == name)


@functools.cache
def _pulsar(name):
    from jaxtiming.release import check_release, load_release_pulsar

    f = _files(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        [par] = check_release([f], ephem="DE421")      # an unsupported BINARY fails here, fast
        return load_release_pulsar(f, par=par, ephem="DE421", clock_dir=CLOCK)


@functools.cache
def _fit(name):
    return wls_fit(_pulsar(name), iterations=1)


def residual_difference(ours, pint, period_s):
    """ours − PINT [s] with the mean removed, whole pulse periods folded (pulse numbering is
    relative to different zero epochs); returns (difference, number of TOAs folded)."""
    d = np.asarray(ours) - np.asarray(pint)
    d = d - np.median(d)
    k = np.round(d / period_s)
    d = d - k * period_s
    return d - d.mean(), int(np.count_nonzero(k))


def _ref(name):
    return np.load(REF / f"{name}.npz")


def test_reference_files_present():
    assert len(NAMES) == 31, NAMES
    assert {_binary(n) for n in NAMES} == {"none", "DD", "ELL1", "DDK"}


@pytest.mark.parametrize("name", _params(NAMES, "prefit"))
def test_prefit_residuals_match_pint(name, shared_data):
    psr = _pulsar(name)
    ref = _ref(name)
    assert len(psr.toas) == len(ref["mjd"])
    # same TOAs in the same order: PINT's MJD column holds the clock-corrected arrival time
    # (site clock → UTC, up to 0.23 s for some Arecibo backends), ours the tim file's
    assert np.max(np.abs(psr.tim.mjd - ref["mjd"])) * 86400 < 1.0
    assert np.array_equal(psr.tim.freq_mhz, ref["freq_mhz"])
    d, folded = residual_difference(psr.residuals(), ref["resid_s"], 1.0 / psr.params["F0"])
    rms, mx = float(np.sqrt(np.mean(d**2))), float(np.max(np.abs(d)))
    print(f"\n{name}: {len(d)} TOAs, rms {rms * 1e9:.3f} ns, max {mx * 1e9:.3f} ns, {folded} folded")
    assert rms <= RMS_TOL_S and mx <= MAX_TOL_S, (rms, mx)


def _our_name(pint_name):
    return {"A1DOT": "XDOT", "E": "ECC"}.get(pint_name, pint_name)


@pytest.mark.parametrize("name", _params(DESIGN, "design"))
def test_design_matrix_matches_pint(name, shared_data):
    psr = _pulsar(name)
    ref = _ref(name)
    cols = [_our_name(str(c)) for c in ref["design_names"]]
    # PINT 1.1.8's analytic designmatrix (``d_phase_d_param``) and the stored finite differences
    # (``abs_phase=False``) leave out the TZR TOA's own derivative, which our absolute phase
    # carries (one constant row subtracted from every row, absorbed by the Offset): compare the
    # relative-phase matrix, and check that the two differ by that one row only
    rel = replace(psr, data={k: v for k, v in psr.data.items() if k != "tzr"})
    M = rel.design_matrix(fit=tuple(cols))
    if "tzr" in psr.data:
        d = psr.design_matrix(fit=tuple(cols)) - M
        assert np.max(np.abs(d - d[:1]) / np.max(np.abs(M), axis=0)) < 1e-9
    P = ref["design"].astype(np.float64)
    fd = dict(zip((str(c) for c in ref["design_fd_names"]), ref["design_fd"].T)) if "design_fd" in ref.files else {}
    bad = []
    for i, k in enumerate(cols):
        refcol, tol = (fd[k], DESIGN_FD_TOL) if k in fd else (P[:, i], DESIGN_TOL)
        dev = float(np.max(np.abs(M[:, i] - refcol)) / np.max(np.abs(refcol)))
        print(f"  {name} {k:9s} {dev:.2e}{' (FD)' if k in fd else ''}")
        if not dev <= tol:
            bad.append((k, dev))
    assert not bad, bad


@pytest.mark.parametrize("name", _params(NAMES, "postfit"))
def test_postfit_wrms_matches_pint(name, shared_data):
    from jaxtiming.fit import weighted_rms

    ref = _ref(name)
    res = _fit(name)
    psr = _pulsar(name)
    # PINT's fit_toas(maxiter=1) re-evaluates the model at the fitted values: so do we (the
    # linearised r − MΔp agrees to 1e-6 except where the step is nonlinear: DDK's KIN)
    ours = weighted_rms(psr.residuals({**psr.params, **res.values}), psr.sigma_s) * 1e6
    pint = float(ref["postfit_wrms_us"])
    if not np.isfinite(pint):
        pytest.skip(f"PINT's own fit failed, no reference: {ref['fit_error']}")
    print(f"\n{name}: post-fit wrms {ours:.6f} us, PINT {pint:.6f} us ({ours / pint - 1:+.2e}); "
          f"{len(res.names)} vs {len(ref['fit_params']) + 1} fitted")
    # the same fitted set (PINT lists free parameters without Offset; ecliptic names there)
    assert len(res.names) == len(ref["fit_params"]) + 1
    assert abs(ours / pint - 1) <= WRMS_RTOL


def test_noise_file_reader(tmp_path):
    from jaxtiming.errors import ParseError
    from jaxtiming.noise import read_noise_file

    f = tmp_path / "X_noise.txt"
    f.write_text("efac-A 1.5\nequad-A -6\njitter_q-A -7\nRN-Amplitude -14\nRN-spectral-index 4.3\n")
    n = read_noise_file(f)
    assert n["efac"] == {"A": 1.5} and n["red"] == {"log10_A": -14.0, "gamma": 4.3}
    assert n["equad_s"]["A"] == pytest.approx(1e-6, rel=1e-15)
    assert n["ecorr_s"]["A"] == pytest.approx(1e-7, rel=1e-15)
    f.write_text("efac-A 1.5\nequad-A x\n")
    with pytest.raises(ParseError, match=r"X_noise.txt:2: equad-A"):
        read_noise_file(f)
    f.write_text("efac-A 1.5\nbogus 3\n")
    with pytest.raises(ParseError, match=r"X_noise.txt:2: unknown key 'bogus'"):
        read_noise_file(f)


def test_white_noise_is_t2equad_then_efac():
    """σ' = EFAC √(σ² + EQUAD²) per -f value (hand-computed numbers); unknown backends warned."""
    from dataclasses import dataclass

    from jaxtiming.noise import apply_white_noise

    @dataclass(frozen=True)
    class T:
        error_us: np.ndarray
        flags: tuple

    t = T(np.array([3.0, 3.0, 1.0]), ({"f": "A"}, {"f": "B"}, {"f": "C"}))
    noise = {"efac": {"A": 2.0, "B": 1.0, "Z": 1.1}, "equad_s": {"A": 4e-6}, "ecorr_s": {}, "red": {}}
    with pytest.warns(UserWarning) as rec:
        out, rep = apply_white_noise(t, noise, source="x")
    np.testing.assert_allclose(out.error_us, [10.0, 3.0, 1.0], rtol=1e-15)
    assert rep["unmatched"] == ["Z"] and rep["no_efac"] == 1
    assert any("select no TOA: Z" in str(w.message) for w in rec)


def _link_release(tmp_path, names):
    d = tmp_path / "rel"
    d.mkdir()
    for n in names:
        for suffix in ("_NANOGrav_9yv1.gls.par", "_NANOGrav_9yv1.tim", "_noise.txt"):
            (d / f"{n}{suffix}").symlink_to(NG9 / f"{n}{suffix}")
    return d


def test_pairing_errors_name_the_files(tmp_path):
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.release import find_pairs

    (tmp_path / "A.gls.par").write_text("PSR A\n")
    (tmp_path / "A.tim").write_text("FORMAT 1\n")
    (tmp_path / "B.par").write_text("PSR B\n")
    (tmp_path / "C.tim").write_text("FORMAT 1\n")
    (tmp_path / "C.x.tim").write_text("FORMAT 1\n")
    with pytest.raises(JaxtimingError) as exc:
        find_pairs(tmp_path)
    msg = str(exc.value)
    assert "\n" not in msg and "B.par has no tim file" in msg and "C.tim, C.x.tim" in msg
    (tmp_path / "B.par").unlink()
    for f in ("C.tim", "C.x.tim"):
        (tmp_path / f).unlink()
    [f] = find_pairs(tmp_path)
    assert (f.stem, f.par.name, f.tim.name) == ("A", "A.gls.par", "A.tim")


def test_unsupported_binaries_reported_at_once_before_barycentring(tmp_path, shared_data):
    """Every unsupported BINARY of a release in one message, from the par files alone (< 1 s).
    Every model of the 9-year release is supported now, so two of its par files are given a
    model we do not implement (``BINARY DDGR``) in a copy of the release."""
    import re
    import time

    from jaxtiming.cli import main
    from jaxtiming.errors import ModelError
    from jaxtiming.model.timing import SUPPORTED_BINARIES
    from jaxtiming.release import check_release, find_pairs

    assert "DDGR" not in SUPPORTED_BINARIES
    renamed = ["J0023+0923", "J1909-3744"]
    d = _link_release(tmp_path, renamed + ["J0030+0451"])
    for n in renamed:
        par = d / f"{n}_NANOGrav_9yv1.gls.par"
        text = par.read_text()
        par.unlink()
        par.write_text(re.sub(r"^BINARY\s+\S+", "BINARY DDGR", text, flags=re.M))
    files = find_pairs(d, noise_dir=d)
    t0 = time.perf_counter()
    with pytest.raises(ModelError) as exc:
        check_release(files, ephem="DE421")
    assert time.perf_counter() - t0 < 1.0
    msg = str(exc.value)
    assert "2 of 3 pulsars" in msg and all(n in msg for n in renamed) and "J0030" not in msg
    # without an explicit ephemeris, the par files' DE430 is reported too, in the same message
    with pytest.raises(ModelError, match=r"EPHEM DE430 \(3: "):
        check_release(files)
    assert main(["residuals", "--array", str(d), "--noise", str(d), "--ephem", "DE421"]) == 2


def test_cli_array_table_matches_pint(tmp_path, shared_data, capsys):
    """``jaxtiming residuals --array DIR --noise DIR --json`` on two isolated pulsars: the rows'
    post-fit wrms agree with PINT's stored ones (same 2 % bound as above) and the ephemeris
    substitution is recorded."""
    import json

    from jaxtiming.cli import main

    d = _link_release(tmp_path, ["J0030+0451", "J1024-0719"])
    assert main(["residuals", "--array", str(d), "--noise", str(d), "--ephem", "DE421",
                 "--clock-dir", str(CLOCK), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["pulsars"]
    assert [r["pulsar"] for r in rows] == ["J0030+0451", "J1024-0719"]
    for r in rows:
        ref = _ref(r["pulsar"])
        assert r["ntoa"] == len(ref["mjd"]) and r["ephem"] == "DE421 (replaces DE430)"
        assert abs(r["postfit_wrms_us"] / float(ref["postfit_wrms_us"]) - 1) <= WRMS_RTOL
        assert any("replaced by DE421" in w for w in r["warnings"])


def test_missing_par_ephemeris_is_one_line_error_before_barycentring(shared_data, monkeypatch):
    import jaxtiming.pulsar.load as loader
    from jaxtiming.pulsar import load_pulsar
    from jaxtiming.toas.ephemeris import EphemerisError

    def no_barycentring(*a, **k):
        raise AssertionError("barycentring started before the ephemeris was checked")

    monkeypatch.setattr(loader, "toas_from_tim", no_barycentring)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(EphemerisError) as exc:
            load_pulsar(NG9 / "J0030+0451_NANOGrav_9yv1.gls.par", NG9 / "J0030+0451_NANOGrav_9yv1.tim")
    msg = str(exc.value)
    assert "\n" not in msg and "J0030+0451_NANOGrav_9yv1.gls.par:375: EPHEM DE430" in msg and "de430.bsp" in msg
