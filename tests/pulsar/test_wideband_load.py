"""Wideband inputs at load (``jaxtiming.pulsar.wideband``): what is read, and every bad input a
one-line error naming the file, line and key *before* any barycentring.

The files are small synthetic ones written by the tests (an isolated pulsar at Arecibo, two
receivers); the physics against PINT is in ``tests/release/test_ng12_wideband.py``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from jaxtiming.errors import ParseError

PAR = """PSRJ J0000+0000
RAJ 12:00:00.0 1
DECJ 10:00:00.0 1
F0 200.0 1
F1 -1e-15 1
PEPOCH 55000
DM 10.0 1
DMDATA 1
DMEFAC -fe A 1.5
DMEFAC -fe B 2.0
DMEQUAD -fe B 0.0003
DMJUMP -fe A 0.001
EPHEM DE421
"""


def _tim(n=40, *, drop_dm_at=None, dme="0.0004"):
    lines = ["FORMAT 1"]
    rng = np.random.default_rng(1)
    for i in range(n):
        fe = "A" if i % 2 else "B"
        wb = "" if i == drop_dm_at else f" -pp_dm {10.0 + 1e-3 * rng.normal():.7f} -pp_dme {dme}"
        lines.append(f"t{i} {1400 if fe == 'A' else 430}.0 {55000 + 10 * i}.123 1.0 ao -fe {fe}{wb}")
    return "\n".join(lines) + "\n"


@pytest.fixture
def files(tmp_path):
    def make(par=PAR, tim=None):
        (tmp_path / "p.par").write_text(par)
        (tmp_path / "p.tim").write_text(_tim() if tim is None else tim)
        return tmp_path / "p.par", tmp_path / "p.tim"
    return make


@pytest.fixture
def no_barycentring(monkeypatch):
    """Fail the test if the loader reaches the barycentring step."""
    import jaxtiming.pulsar.load as load

    def boom(*a, **k):
        raise AssertionError("barycentring started before the input was checked")
    monkeypatch.setattr(load, "toas_from_tim", boom)


def _load(par, tim):
    from jaxtiming.pulsar import load_pulsar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(par, tim)


def test_wideband_pulsar_reads_dm_data_noise_and_jumps(files):
    par, tim = files()
    psr = _load(par, tim)
    assert psr.is_wideband and psr.spec.dmjumps == ("DMJUMP1",)
    from jaxtiming.io.tim import read_tim, wideband_dm

    dm, err = wideband_dm(read_tim(tim))
    a = np.array([f["fe"] == "A" for f in psr.tim.flags])
    # PINT's ScaleDmError: DMEQUAD in quadrature first, then DMEFAC
    want = np.where(a, 1.5 * err, 2.0 * np.hypot(err, 0.0003))
    assert np.allclose(psr.dm_sigma, want, rtol=1e-15)
    # the DM model: DM − DMJUMP on receiver A (PINT's DispersionJump sign), no DMX here
    assert np.allclose(psr.dm_residuals(), dm - (10.0 - 0.001 * a), rtol=0, atol=1e-12)
    r, d, M, Md = psr.wideband_blocks(fit=("Offset", "F0", "DM", "DMJUMP1"))
    assert np.allclose(Md[:, 0], 0) and np.allclose(Md[:, 1], 0)           # Offset, F0: no DM
    assert np.allclose(Md[:, 2], 1.0)                                       # DM
    assert np.allclose(Md[:, 3], -a.astype(float))                          # DMJUMP: −1 on its TOAs
    assert np.allclose(M[:, 3], 0)                                          # DMJUMP: no delay


def test_wls_of_both_blocks_equals_gls_with_white_noise(files):
    """Without correlated noise the joint WLS fit is the joint GLS one (same stacked algebra)."""
    from jaxtiming.fit import fit

    par, tim = files()
    psr = _load(par, tim).with_fit(("RAJ", "DECJ", "F0", "F1", "DM", "DMJUMP1"))
    w, g = fit(psr), fit(psr, fitter="gls", noise="white")
    assert w.dof == g.dof == 2 * len(psr.toas) - len(w.names)
    assert np.allclose(w.offsets / w.formal_error, g.offsets / g.formal_error, rtol=0, atol=1e-6)
    assert np.allclose(w.formal_error, g.formal_error, rtol=1e-9)
    assert abs(w.chi2_linearised / g.chi2_linearised - 1) < 1e-9
    # re-evaluated: the same χ² of both blocks, up to F0's sub-ulp part, which the GLS carries and the
    # WLS rounds (1.5e-8 relative on these unfitted synthetic TOAs, residuals of ~1e-3 s)
    assert abs(w.chi2 / g.chi2 - 1) < 1e-6
    assert w.dm_wrms is not None and len(w.dm_postfit_residuals) == len(psr.toas)


@pytest.mark.parametrize("case, match", [
    ("missing_dm", r"p\.tim:\d+: wideband TOA without -pp_dm -pp_dme \(39 of 40 TOAs carry -pp_dm"),
    ("bad_dme", r"p\.tim:2: -pp_dme 0 must be > 0"),
    ("no_dm_data", r"p\.par:8: DMDATA 1 but .*p\.tim has no wideband DM measurements \(-pp_dm flags\)"),
    ("dmjump_absent_receiver", r"p\.par:14: DMJUMP2 \(-fe C\) selects no TOA of .*p\.tim"),
])
def test_bad_wideband_input_is_one_line_before_barycentring(files, no_barycentring, case, match):
    par, tim = {"missing_dm": lambda: files(tim=_tim(drop_dm_at=7)),
                "bad_dme": lambda: files(tim=_tim(dme="0")),
                "no_dm_data": lambda: files(tim="\n".join(ln.split(" -pp_dm")[0] for ln in _tim().splitlines())),
                "dmjump_absent_receiver": lambda: files(par=PAR + "DMJUMP -fe C 0.002\n")}[case]()
    with pytest.raises(ParseError, match=match) as e:
        _load(par, tim)
    assert "\n" not in str(e.value)


def test_dm_measurements_without_dmdata_are_a_narrowband_fit_and_say_so(files):
    from jaxtiming.pulsar import load_pulsar

    par, tim = files(par=PAR.replace("DMDATA 1", "DMDATA 0"))
    with pytest.warns(UserWarning, match=r"40 of 40 TOAs carry -pp_dm DM measurements and wideband keys "
                                         r"DMEFAC, DMEQUAD, DMJUMP, but the par file has no DMDATA 1"):
        psr = load_pulsar(par, tim)
    assert not psr.is_wideband and "DMJUMP1" not in psr.params
    with pytest.raises(Exception, match="no wideband DM measurements"):
        psr.dm_residuals()


def test_dmjump_round_trips_through_write_par(files, tmp_path):
    import io

    from jaxtiming.io.par import read_par, write_par

    par, _ = files()
    pf = read_par(par)
    assert pf.dmdata and [j.name for j in pf.dmjumps] == ["DMJUMP1"] and pf.params["DMJUMP1"] == 0.001
    out = io.StringIO()
    write_par(pf, out, params={"DMJUMP1": 0.00123})
    (tmp_path / "w.par").write_text(out.getvalue())
    back = read_par(tmp_path / "w.par")
    assert back.params["DMJUMP1"] == 0.00123 and back.dmjumps[0].selector == ("-fe", "A")
    assert [(t.kind, t.value, t.x) for t in back.dm_noise] == [(t.kind, t.value, t.x) for t in pf.dm_noise]


def test_fake_wideband_toas_read_back_as_the_model(files, tmp_path):
    """``fake_toas`` of a wideband par: noise-free TOAs and DMs sit on the model (time residuals
    below its 1e-10 s convergence bound, DM residuals at round-off); with noise, the DM residuals
    are white at the scaled σ (χ²/N within 5 standard errors √(2/N) of 1)."""
    from jaxtiming.io.tim import read_tim, write_tim
    from jaxtiming.pulsar import load_pulsar
    from jaxtiming.simulate.fake import fake_toas

    par, tim = files(tim=_tim(n=200))
    for noise in (False, True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            new, _ = fake_toas(par, read_tim(tim), noise=noise, seed=3)
            write_tim(new, str(tmp_path / "f.tim"))
            psr = load_pulsar(par, tmp_path / "f.tim")
        d = psr.dm_residuals()
        if not noise:
            assert np.max(np.abs(psr.residuals())) < 1e-9 and np.max(np.abs(d)) < 1e-12
        else:
            chi2 = float(np.sum((d / psr.dm_sigma) ** 2))
            assert abs(chi2 / len(d) - 1) < 5 * np.sqrt(2 / len(d)), chi2 / len(d)


def test_inject_array_draws_the_dm_measurement_noise_and_leaves_the_background_out_of_it(tmp_path):
    """``inject --array`` on a wideband release: the written ``-pp_dm`` differ from the release's by
    a white draw at the scaled σ (χ²/N within 5 standard errors of 1), the same DMs are written
    without noise (the background does not move them), and the TOAs move in both cases."""
    from jaxtiming.io.tim import read_tim, wideband_dm
    from jaxtiming.pulsar import load_pulsar
    from jaxtiming.release import InjectArrayConfig, inject_release

    rel = tmp_path / "rel"
    rel.mkdir()
    (rel / "J0000+0000.par").write_text(PAR + "PX 1.0\n")
    # an enterprise noise dictionary names backends by -f
    (rel / "J0000+0000.tim").write_text(_tim(n=200).replace("-fe A", "-fe A -f A_X").replace("-fe B", "-fe B -f B_X"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(rel / "J0000+0000.par", rel / "J0000+0000.tim")
        dm0, _ = wideband_dm(psr.tim)
        for noise in (True, False):
            out = tmp_path / f"out_{noise}"
            inject_release(InjectArrayConfig(array=str(rel), realisations=2, amplitude=1e-14, noise=noise,
                                             sources=50), out, log=lambda *a: None)
            for r in range(2):
                tim = read_tim(out / f"real_{r:04d}" / "J0000+0000.tim")
                dm, _ = wideband_dm(tim)
                assert np.any(tim.mjd_frac != psr.tim.mjd_frac)
                if noise:
                    chi2 = float(np.sum(((dm - dm0) / psr.dm_sigma) ** 2))
                    assert abs(chi2 / len(dm) - 1) < 5 * np.sqrt(2 / len(dm)), chi2 / len(dm)
                else:
                    assert np.array_equal(dm, dm0)
