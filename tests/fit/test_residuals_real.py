"""Real data, end to end: phase-connected post-fit residuals (issue 7).

Measured states (this machine, DE421 for every set; the IPTA DR2 par asks for DE436, which is
not installed, so the J0437 fixture substitutes DE421 explicitly, ``ephem="DE421"``):

* J0437-4715 legacy TOAs (2847, the paper's set) with the IPTA DR2 par refitted (its 31 fitted
  JUMPs, 13 of which select legacy TOAs, one held fixed), clock chain PKS → GPS → UTC → TT(BIPM2015),
  TCB → TDB on reading, NE_SW = 4 cm⁻³, TNEF/TNEQ weights: post-fit wrms 0.287 µs (χ²/dof 3.8;
  the par's TempoNest red noise is not in the weights), 0.270 µs with the tim-file errors only.
  Bound: the issue's 0.30 µs (1.5 × the paper's 0.199 µs).
* J1713+0747 PPTA DR1E cut at MJD ≤ 54546.81 (442 TOAs, all bands), DMMODEL nodes held at the par
  values: 0.470 µs (χ²/dof 5.5).  PINT reaches about 0.46 µs on the 20-cm subset without DMMODEL;
  ours without DMMODEL (DM fitted) is 0.466 µs.  Bound 0.42–0.50 µs: ±6 % around the measurement,
  room for ephemeris/IERS-table versions (ns) and fit iterations, but not for a lost JUMP, a wrong
  JUMP sign or lost phase connection (each ≥ 1 µs), nor for weights that are too large.
* J1713+0747 NANOGrav 11-yr excerpt (2000 TOAs, Arecibo + GBT): ecliptic par converted to
  equatorial, 31 DMX ranges, FD1–FD5, T2EFAC/T2EQUAD from the par (ECORR parsed, not weighted),
  ``-to`` offsets: post-fit wrms 0.171 µs, χ²/dof 1.11 (ECORR left out, so slightly above 1).
"""

import json
import warnings

import numpy as np
import pytest

from conftest import DATA

J0437_PAR = DATA / "J0437-4715_IPTADR2" / "J0437-4715.IPTADR2.par"
J0437_TIM = DATA / "J0437-4715_IPTADR2" / "tims" / "J0437-4715_ppta_legacy.tim"
J1713_PAR = DATA / "J1713+0747_PPTA_DR1E" / "J1713+0747.par"
J1713_TIM = DATA / "J1713+0747_PPTA_DR1E" / "J1713+0747.tim"
NG = DATA / "J1713+0747_NANOGrav_11yv0_short"
CLOCK = DATA / "clock"

#: The issue's bound: 1.5 × the paper's 0.199 µs.
J0437_WRMS_MAX_US = 0.30
#: Measured 0.470 µs; ±6 % (see the module docstring).
J1713_WRMS_US = (0.42, 0.50)
#: Measured (3 iterations, re-evaluated model) 0.178 µs, χ²/dof 1.20.
NANOGRAV_WRMS_MAX_US = 0.19
NANOGRAV_CHI2R = (0.9, 1.3)


def _load(par, tim, **kw):
    from jaxtiming.pulsar import load_pulsar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(par, tim, clock_dir=CLOCK, **kw)


@pytest.fixture(scope="module")
def j0437(shared_data):
    return _load(J0437_PAR, J0437_TIM, ephem="DE421")      # the par's DE436 is not installed


# slow (about 50 s on 2 cores): the other J0437-4715 real-TOA fit, test_paper_table_solution_on_the_real_toas,
# and the noise-term counts of test_noise_model stay in the default run
@pytest.mark.slow
def test_j0437_legacy_ipta_dr2_refitted(j0437):
    from jaxtiming.fit import contributions, residuals_report

    psr = j0437
    assert len(psr.toas) == 2847
    assert psr.spec.solar_wind and psr.spec.dm_series == "tempo2"
    # the legacy TOAs carry the four TNEF/TNEQ groups of the par (18 groups select none)
    assert psr.noise["applied"]["TNEF"] == 2847 and psr.noise["applied"]["TNEQ"] == 2847
    rep = residuals_report(psr, fit=True, iterations=2)
    print(f"\nJ0437-4715 legacy: pre-fit {rep['prefit']['wrms_us']:.3f} us, post-fit "
          f"{rep['postfit']['wrms_us']:.4f} us, chi2r {rep['postfit']['chi2_reduced']:.2f}")
    assert rep["postfit"]["wrms_us"] <= J0437_WRMS_MAX_US
    # phase connection from the published solution: the pre-fit residuals are already at the
    # µs level (a wrong JUMP sign gave 150 µs, a lost pulse ±2.9 ms)
    assert rep["prefit"]["wrms_us"] < 3.0
    # the solar wind (NE_SW = 4 cm^-3, J0437 at ≥ 67° elongation): a 40-ns annual delay, nearly
    # all absorbed by the astrometric fit — switching it off moves the wrms by < 5 ns
    c = contributions(psr, ["solar_wind"])["solar_wind"]
    print(f"solar wind: std {c['std_us'] * 1e3:.1f} ns, ptp {c['ptp_us'] * 1e3:.1f} ns, "
          f"wrms change when off {c['delta_us'] * 1e3:+.2f} ns")
    assert 0.02 < c["ptp_us"] < 0.08 and abs(c["delta_us"]) < 0.005


@pytest.mark.parametrize("name", ["J0437-4715", "J1713+0747"])
def test_paper_table_solution_on_the_real_toas(shared_data, name):
    """The paper's own Table 1/2 solution (the built-in par files, JUMPs per -f group fitted
    from 0) on the public TOAs: phase-connected, post-fit wrms within the issue's bound for
    J0437-4715 (measured 0.269 µs) and within the DR1E bounds for J1713+0747 (0.454 µs).  The
    switch that shows why the tables are TCB: the same values read as TDB are not phase-connected
    (pre-fit wrms above 1 ms; measured 1.66 ms and 1.21 ms: random phases)."""
    from jaxtiming.fit import residuals_report
    from jaxtiming.io.par import parse_par
    from jaxtiming.io.tim import read_tim
    from jaxtiming.pulsar import select_tim, with_flag_jumps
    from jaxtiming.simulate.builtin import builtin_par_path, read_builtin_par

    tim = read_tim(J0437_TIM if name == "J0437-4715" else J1713_TIM)
    if name == "J1713+0747":
        tim = select_tim(tim, tim.mjd <= 54546.81)
    par = with_flag_jumps(read_builtin_par(name), tim, "f")
    rep = residuals_report(_load(par, tim), fit=True, iterations=3)
    lo, hi = (0.0, J0437_WRMS_MAX_US) if name == "J0437-4715" else J1713_WRMS_US
    assert lo <= rep["postfit"]["wrms_us"] <= hi, rep["postfit"]
    text = builtin_par_path(name).read_text()
    assert "UNITS          TCB" in text
    as_tdb = with_flag_jumps(parse_par(text.replace("UNITS          TCB", "UNITS          TDB")), tim, "f")
    rep_tdb = residuals_report(_load(as_tdb, tim), fit=False)
    assert rep_tdb["prefit"]["wrms_us"] > 1000.0, rep_tdb["prefit"]


def test_j1713_dr1e_cut(shared_data):
    from jaxtiming.fit import residuals_report
    from jaxtiming.model.design import residuals_and_design_jit

    psr = _load(J1713_PAR, J1713_TIM, mjd_range=(0.0, 54546.81))
    assert len(psr.toas) == 442 and len(psr.spec.dmoff) == 7
    n_programs = residuals_and_design_jit._cache_size()
    rep = residuals_report(psr, fit=True, iterations=2)
    # a DMMODEL runs in the pulsar's own layout: both iterations run one compiled program (the
    # stepped parameters keep their Python-float type; a np.float64 retraced the second one)
    assert residuals_and_design_jit._cache_size() == n_programs + 1
    print(f"\nJ1713+0747 DR1E <= 54546.81: post-fit {rep['postfit']['wrms_us']:.4f} us, "
          f"chi2r {rep['postfit']['chi2_reduced']:.2f}")
    assert J1713_WRMS_US[0] <= rep["postfit"]["wrms_us"] <= J1713_WRMS_US[1]


def test_nanograv_j1713_parses_and_fits(shared_data):
    from jaxtiming.fit import residuals_report

    psr = _load(NG / "J1713+0747_NANOGrav_11yv0_short.gls.par", NG / "J1713+0747_NANOGrav_11yv0_short.tim")
    assert len(psr.toas) == 2000
    assert len(psr.spec.dmx) == 31 and psr.spec.fd == ("FD1", "FD2", "FD3", "FD4", "FD5")
    assert sum(k.startswith("DMX_") for k in psr.fit_names) == 31
    assert {"FD1", "FD5", "RAJ", "PMDEC"} <= set(psr.fit_names)
    assert len(psr.noise["ecorr"]) == 4                  # parsed and reported, not weighted
    # The re-evaluated model (what is reported since issue 25): 2 iterations leave the DDK fit
    # unconverged (measured wrms 0.96 µs; the linearised r − MΔp said 0.171 µs), 3 reach 0.178 µs.
    rep = residuals_report(psr, fit=True, iterations=3)
    pf = rep["postfit"]
    print(f"\nNANOGrav J1713+0747: post-fit {pf['wrms_us']:.4f} us, chi2r {pf['chi2_reduced']:.3f}")
    assert pf["wrms_us"] <= NANOGRAV_WRMS_MAX_US
    assert NANOGRAV_CHI2R[0] <= pf["chi2_reduced"] <= NANOGRAV_CHI2R[1]


def test_cli_residuals_json(tmp_path, capsys, shared_data):
    from jaxtiming.cli import main

    png = tmp_path / "r.png"
    rc = main(["residuals", "--par", str(NG / "J1713+0747_small.gls.par"), "--tim",
               str(NG / "J1713+0747_small.tim"), "--clock-dir", str(CLOCK), "--json", "-o", str(png)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ntoa"] == 12 and set(out) == {"ntoa", "prefit"} and out["prefit"]["wrms_us"] > 0
    assert png.stat().st_size > 1000


def test_cli_residuals_fit_json_and_bad_input(tmp_path, capsys, shared_data):
    from jaxtiming.cli import main

    tim = tmp_path / "t.tim"
    lines = (NG / "J1713+0747_small.tim").read_text().splitlines()
    tim.write_text("\n".join(lines) + "\n")
    par = tmp_path / "p.par"
    text = (NG / "J1713+0747_small.gls.par").read_text()
    # fit only DM (and the offset): 12 sub-band TOAs of one epoch constrain little else
    out_lines = []
    for ln in text.splitlines():
        t = ln.split()
        if t[:1] == ["JUMP"] and len(t) >= 5:
            t[4] = "0"
        elif len(t) >= 3 and t[2] == "1":
            t[2] = "0"
        elif t[:1] == ["DM"]:
            t.append("1")
        out_lines.append(" ".join(t))
    par.write_text("\n".join(out_lines) + "\n")
    rc = main(["residuals", "--par", str(par), "--tim", str(tim), "--clock-dir", str(CLOCK), "--json",
               "--fit"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ntoa"] == 12 and set(out["postfit"]) == {"wrms_us", "chi2_reduced"}
    assert out["postfit"]["wrms_us"] < out["prefit"]["wrms_us"] and out["postfit"]["chi2_reduced"] > 0
    bad = tmp_path / "bad.par"
    bad.write_text(text + "TNEF -f L-wide_ASP x1.0\n")
    rc = main(["residuals", "--par", str(bad), "--tim", str(tim), "--json"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "bad.par:" in err and "TNEF" in err and "x1.0" in err


# --- the new model pieces against closed forms -----------------------------------------------

def test_solar_wind_dm_against_line_of_sight_integral():
    """n0 (AU/r)² integrated from the observatory to infinity, by quadrature, against the closed form."""
    import jax.numpy as jnp
    from scipy.integrate import quad

    from jaxtiming.constants import AU_LS, AU_M, PC_M
    from jaxtiming.model.dispersion import solar_wind_dm

    n0, r = 4.0, 0.98 * AU_LS
    for elong_deg in (30.0, 67.0, 90.0, 150.0):
        e = np.radians(elong_deg)
        sun = np.array([r, 0.0, 0.0])                              # observatory → Sun [lt-s]
        n = np.array([np.cos(e), np.sin(e), 0.0])                  # pulsar direction
        dm = float(solar_wind_dm(jnp.asarray(sun[None]), jnp.asarray(n), n0)[0])
        # DM = ∫₀^∞ n0 AU² / |s n̂ − r_sun|² ds (adaptive quadrature, relative error ≲ 1e-10)
        ref, _ = quad(lambda s: n0 * AU_LS**2 / (s * s + r * r - 2 * s * r * np.cos(e)), 0.0, np.inf,
                      epsabs=0.0, epsrel=1e-12, limit=200)
        ref *= AU_M / AU_LS / PC_M                                 # lt-s → m → pc
        assert dm == pytest.approx(ref, rel=1e-9), elong_deg


def test_dm_series_fd_dmx_dmmodel():
    import jax.numpy as jnp

    from jaxtiming.model.dispersion import dm_value, fd_delay

    t = jnp.asarray([-3.0, 0.0, 2.0])
    p = {"DM": 10.0, "DM1": 0.1, "DM2": 0.02}
    np.testing.assert_allclose(dm_value(p, t, series="tempo2"), 10 + 0.1 * t + 0.02 * t**2, rtol=1e-15)
    np.testing.assert_allclose(dm_value(p, t, series="taylor"), 10 + 0.1 * t + 0.01 * t**2, rtol=1e-15)
    f = jnp.asarray([500.0, 1000.0, 2000.0, jnp.inf])
    x = np.log(np.array([0.5, 1.0, 2.0]))
    got = np.asarray(fd_delay({"FD1": 1e-6, "FD2": -2e-7}, f, ("FD1", "FD2")))
    np.testing.assert_allclose(got[:3], 1e-6 * x - 2e-7 * x**2, rtol=1e-14, atol=1e-22)
    assert got[3] == 0.0


def test_dmx_and_dmmodel_in_the_model():
    from jaxtiming.constants import DM_CONST
    from jaxtiming.model.timing import build_model, delays
    from jaxtiming.toas.container import Toas

    n = 5
    mjd = np.array([55000, 55001, 55002, 55003, 55004])
    toas = Toas(mjd_int=mjd, mjd_frac=np.full(n, 0.5), tdb_int=mjd, tdb_frac=np.full(n, 0.5),
                freq_mhz=np.full(n, 1000.0), error_us=np.ones(n), ssb_obs_pos_ls=np.zeros((n, 3)),
                ssb_obs_vel_c=np.zeros((n, 3)), obs_sun_pos_ls=np.zeros((n, 3)), site=np.array(["@"] * n))
    base = {"F0": 100.0, "RAJ": 1.0, "DECJ": 10.0, "DM": 10.0, "DMX_0001": 0.5, "DMOFF_0001": 1.0,
            "DMOFF_0002": 3.0}
    p, data, spec = build_model(base, {"PEPOCH": (55000, 0.0)}, toas, dmx={"DMX_0001": (55000.9, 55002.6)})
    dm = np.asarray(delays(p, data, spec=spec)["dispersion"]) / DM_CONST * 1000.0**2
    np.testing.assert_allclose(dm, [10, 10.5, 10.5, 10, 10], rtol=1e-14)
    # DMMODEL: nodes at 55001.5 (1.0) and 55003.5 (3.0); constant outside, linear between
    p, data, spec = build_model(base, {"PEPOCH": (55000, 0.0)}, toas,
                                dmoff_mjd={"DMOFF_0001": 55001.5, "DMOFF_0002": 55003.5})
    dm = np.asarray(delays(p, data, spec=spec)["dispersion"]) / DM_CONST * 1000.0**2
    np.testing.assert_allclose(dm, [11, 11, 12, 13, 13], rtol=1e-14)


def test_jump_sign_is_tempo2s():
    """A positive JUMP adds to the residuals of its TOAs (Tempo2, PINT): r(J) − r(0) = +J."""
    from jaxtiming.model.timing import build_model, residuals
    from jaxtiming.toas.container import Toas

    n = 4
    mjd = np.array([55000, 55001, 55002, 55003])
    toas = Toas(mjd_int=mjd, mjd_frac=np.full(n, 0.25), tdb_int=mjd, tdb_frac=np.full(n, 0.25),
                freq_mhz=np.full(n, np.inf), error_us=np.ones(n), ssb_obs_pos_ls=np.zeros((n, 3)),
                ssb_obs_vel_c=np.zeros((n, 3)), obs_sun_pos_ls=np.zeros((n, 3)), site=np.array(["@"] * n))
    mask = np.array([0, 1, 0, 1], dtype=bool)
    p, data, spec = build_model({"F0": 100.0, "RAJ": 1.0, "DECJ": 10.0}, {"PEPOCH": (55000, 0.0)}, toas,
                                jumps={"JUMP1": mask})
    r0 = np.asarray(residuals(p, data, spec=spec))
    r1 = np.asarray(residuals({**p, "JUMP1": 1e-4}, data, spec=spec))
    np.testing.assert_allclose(r1 - r0, np.where(mask, 1e-4, 0.0), atol=1e-12)


def test_noise_conventions(tmp_path):
    from jaxtiming.io.par import read_par
    from jaxtiming.io.tim import read_tim
    from jaxtiming.noise import apply_par_white_noise

    tim = tmp_path / "n.tim"
    tim.write_text("FORMAT 1\n"
                   "a 1400 55000.1 1.0 pks -g A -h X\n"
                   "b 1400 55000.2 2.0 pks -g B -h X\n"
                   "c 1400 55000.3 3.0 pks -g C\n")
    par = tmp_path / "n.par"
    par.write_text("PSRJ J0000+0000\nRAJ 00:00:00\nDECJ 00:00:00\nF0 100\nPEPOCH 55000\n"
                   "T2EQUAD -g A 2.0\nT2EFAC -g A 1.5\nTNEF -g B 0.5\nTNEQ -g B -6\nTNEQ -h X -7\n"
                   "ECORR -g C 0.3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pf = read_par(par)
    t, rep = apply_par_white_noise(pf, read_tim(tim))
    # A: Tempo2 T2: 1.5 √(1² + 2²); then TNEQ -h X: √(σ² + 0.1²) (10^-7 s = 0.1 µs; EF 1)
    # B: TempoNest: √((0.5·2)² + 1²) with TNEQ -g B = 10^-6 s = 1 µs (the later TNEQ -h X
    #    line wins for B: 0.1 µs) → √(1 + 0.01)
    # C: untouched (ECORR is reported only)
    expect = [np.hypot(1.5 * np.sqrt(5.0), 0.1), np.sqrt(1.0 + 0.01), 3.0]
    np.testing.assert_allclose(t.error_us, expect, rtol=1e-14)
    assert rep["ecorr"] == [("g", "C", 0.3)]


def test_bad_noise_and_dmoff_lines_name_file_and_line(tmp_path):
    from jaxtiming.errors import ModelError, ParseError
    from jaxtiming.io.par import read_par
    from jaxtiming.pulsar import load_pulsar

    head = "PSRJ J0000+0000\nRAJ 00:00:00\nDECJ 00:00:00\nF0 100\nPEPOCH 55000\n"
    for line, what in [("TNEF -group\n", "TNEF"), ("DMOFF 55000\n", "DMOFF"),
                       ("DMOFF 55000 1e-3x\n", "1e-3x")]:
        p = tmp_path / "b.par"
        p.write_text(head + line)
        with pytest.raises(ParseError) as e:
            read_par(p)
        assert str(e.value).startswith(f"{p}:6:") and what in str(e.value)
    p = tmp_path / "d.par"
    p.write_text(head + "DMX_0001 1e-3 1\n")
    tim = tmp_path / "d.tim"
    tim.write_text("FORMAT 1\na 1400 55000.1 1.0 @\nb 1400 55000.2 1.0 @\n")
    with pytest.raises(ModelError, match="DMX_0001 has no DMXR1_0001"):
        load_pulsar(p, tim)
