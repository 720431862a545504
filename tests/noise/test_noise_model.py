"""Noise models: white conventions, ECORR grouping, power-law normalisation, readers, bad input.

Analytic checks are exact up to float64 rounding (``TOL_EXACT`` = 1e-12 relative); the
power-law weights are compared with PINT 1.1.8's stored ``PLRedNoise`` weights (same formula
and frequencies, so to rounding too).
"""

import json
import math
import warnings

import numpy as np
import pytest

TOL_EXACT = 1e-12
REF = __import__("pathlib").Path(__file__).resolve().parents[1] / "data" / "pint_gls"


def _bind(spec, n=6, flags=None, t=None, freq=None, **kw):
    from jaxtiming.noise import build_noise_model

    flags = flags or tuple({"be": "X"} for _ in range(n))
    t = np.arange(n) * 86400.0 if t is None else t
    return build_noise_model(spec, t_s=t, sigma_s=np.full(n, 1e-6), flags=flags,
                             freq_mhz=np.full(n, 1400.0) if freq is None else freq, **kw)


def test_white_conventions_tempo2_and_temponest():
    from jaxtiming.noise import NoiseSpec, WhiteTerm

    t2 = _bind(NoiseSpec(white=(WhiteTerm("T2EFAC", "be", "X", 2.0, "a"), WhiteTerm("T2EQUAD", "be", "X", 1.0, "b"))))
    # Tempo2: σ'² = EFAC² (σ² + EQUAD²) = 4 (1 + 1) µs²
    assert np.allclose(t2.sigma_s(), math.sqrt(8.0) * 1e-6, rtol=TOL_EXACT)
    tn = _bind(NoiseSpec(white=(WhiteTerm("TNEF", "be", "X", 2.0, "a"), WhiteTerm("TNEQ", "be", "X", -6.0, "b"))))
    # TempoNest: σ'² = EFAC² σ² + EQUAD² = 4 + 1 µs²
    assert np.allclose(tn.sigma_s(), math.sqrt(5.0) * 1e-6, rtol=TOL_EXACT)


def test_ecorr_epochs_follow_pints_rule():
    """dt = 1 s from the epoch's first TOA; singletons get no epoch; selectors in order."""
    from jaxtiming.noise import ecorr_epochs

    t = np.array([0.0, 0.5, 0.999, 1.0, 1.2, 50.0, 100.0, 100.4, 0.2, 0.3])
    a = np.array([1, 1, 1, 1, 1, 1, 1, 1, 0, 0], bool)
    ep, owner = ecorr_epochs(t, [a, ~a])
    assert ep.tolist() == [0, 0, 0, 1, 1, -1, 2, 2, 3, 3]
    assert owner.tolist() == [0, 0, 0, 1]


def test_ecorr_epochs_equal_pints_on_nanograv(shared_data):
    """The stored PINT epochs of B1855+09 (235 epochs, 4 backends) from our grouping of the
    TDB times PINT used (its ``get_tdb_seconds``; the residuals are not needed)."""
    from jaxtiming.io.tim import read_tim
    from jaxtiming.noise import noise_from_nanograv
    from jaxtiming.noise.model import build_noise_model

    d = shared_data / "NANOGrav_9yv1"
    ref = np.load(REF / "B1855+09.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tim = read_tim(d / "B1855+09_NANOGrav_9yv1.tim")
    # site-arrival MJDs stand in for TDB: epochs are ~µs-apart TOAs, gaps ≫ 1 s, and TDB − UTC
    # varies by < 2 ms within a day, far below the 1 s rule
    t = (tim.mjd_int - tim.mjd_int.min()) * 86400.0 + tim.mjd_frac * 86400.0
    nm = build_noise_model(noise_from_nanograv(d / "B1855+09_noise.txt"), t_s=t, sigma_s=tim.error_us * 1e-6,
                           flags=tim.flags, freq_mhz=tim.freq_mhz)
    assert np.array_equal(nm.ecorr_epoch, ref["ecorr_epoch"])
    assert np.allclose(nm.ecorr()[1], ref["ecorr_weight_s2"], rtol=TOL_EXACT)
    assert np.allclose(nm.sigma_s(), ref["sigma_s"], rtol=TOL_EXACT)


def test_powerlaw_normalisation():
    """A²/(12π²) f_yr^(γ−3) f^(−γ) Δf by hand, and against PINT's stored PLRedNoise weights."""
    from jaxtiming.noise import powerlaw_prior, red_noise_basis

    T = 10 * 365.25 * 86400.0
    f = np.arange(1, 4) / T
    fyr = 1 / (365.25 * 86400.0)
    hand = (1e-14) ** 2 / (12 * math.pi**2) * fyr ** (13 / 3 - 3) * f ** (-13 / 3) / T
    assert np.allclose(np.asarray(powerlaw_prior(f, 1 / T, -14.0, 13 / 3)), np.repeat(hand, 2), rtol=TOL_EXACT)
    ref = np.load(REF / "B1937+21.npz")
    T = float(ref["tspan_s"])
    got = np.asarray(powerlaw_prior(np.arange(1, 31) / T, 1 / T, -13.1687, 2.41503))   # its noise.txt
    assert np.allclose(got, ref["rn_weight_s2"], rtol=1e-10)
    F, fk = red_noise_basis(np.array([0.0, T / 4]), 2, T)
    assert np.allclose(np.asarray(F), [[0, 1, 0, 1], [1, 0, 0, -1]], atol=1e-15)


def test_dm_basis_scales_as_nu_minus_2():
    from jaxtiming.noise import NoiseSpec, PowerLaw

    freq = np.array([700.0, 1400.0, 2800.0, 1400.0])
    nm = _bind(NoiseSpec(dm=PowerLaw(-13.0, 3.0, 2), red=PowerLaw(-13.0, 3.0, 2)), n=4, freq=freq)
    Fd, _ = nm.basis(("dm",))
    Fr, _ = nm.basis(("red",))
    assert np.allclose(Fd, Fr * ((1400.0 / freq) ** 2)[:, None], rtol=TOL_EXACT)


def test_par_reader(tmp_path):
    from jaxtiming.noise import RNAMP_FACTOR, noise_from_par

    par = tmp_path / "x.par"
    par.write_text("PSRJ J0000+0000\nRAJ 01:00:00\nDECJ 10:00:00\nF0 100\nPEPOCH 55000\n"
                   "T2EFAC -be X 1.5\nT2EQUAD -be X 0.3\nTNEF -be Y 1.1\nTNEQ -be Y -6.5\n"
                   "ECORR -be X 0.7\nT2ECORR -be Y 0.2\nTNRedAmp -13.5\nTNRedGam 4.0\nTNRedC 12\n"
                   "TNDMAmp -12.9\nTNDMGam 2.2\n")
    s = noise_from_par(par, nmodes=17)
    kinds = [(w.kind, w.value, w.x) for w in s.white]
    assert kinds == [("T2EFAC", "X", 1.5), ("T2EQUAD", "X", 0.3), ("TNEF", "Y", 1.1), ("TNEQ", "Y", -6.5),
                     ("ECORR", "X", 0.7), ("ECORR", "Y", 0.2)]
    assert (s.red.log10_A, s.red.gamma, s.red.nmodes) == (-13.5, 4.0, 12)
    assert (s.dm.log10_A, s.dm.gamma, s.dm.nmodes) == (-12.9, 2.2, 17)
    assert s.white[0].origin.endswith("x.par:6")
    par.write_text("PSRJ J0000+0000\nRAJ 01:00:00\nDECJ 10:00:00\nF0 100\nPEPOCH 55000\nRNAMP 0.05\nRNIDX -4.5\n")
    s = noise_from_par(par)
    # PINT's conversion (PLRedNoise.get_plc_vals): A = RNAMP / (86400·365.24·1e6/(2π√3)), γ = −RNIDX
    assert RNAMP_FACTOR == pytest.approx(86400 * 365.24 * 1e6 / (2 * math.pi * math.sqrt(3)), rel=TOL_EXACT)
    assert s.red.log10_A == pytest.approx(math.log10(0.05 / RNAMP_FACTOR), rel=TOL_EXACT)
    assert s.red.gamma == 4.5 and s.red.nmodes == 30


def test_nanograv_reader(shared_data):
    from jaxtiming.noise import noise_from_nanograv

    s = noise_from_nanograv(shared_data / "NANOGrav_9yv1" / "B1855+09_noise.txt")
    assert [w.kind for w in s.white].count("T2EFAC") == 4 and [w.kind for w in s.white].count("ECORR") == 4
    eq = [w for w in s.white if w.kind == "T2EQUAD" and w.value == "430_PUPPI"][0]
    assert eq.x == pytest.approx(10 ** -7.96027 * 1e6, rel=TOL_EXACT)          # log10 s → µs
    assert (s.red.log10_A, s.red.gamma) == (-13.8485, 3.88472)


def test_json_reader_and_unknown_keys(tmp_path):
    from jaxtiming.noise import NoiseWarning, noise_from_json

    d = {"B1855+09_430_ASP_efac": 1.1, "B1855+09_430_ASP_log10_t2equad": -7.0,
         "B1855+09_L-wide_PUPPI_log10_tnequad": -6.5, "B1855+09_L-wide_PUPPI_log10_ecorr": -6.2,
         "B1855+09_red_noise_log10_A": -13.8, "B1855+09_red_noise_gamma": 3.9,
         "B1855+09_dm_gp_log10_A": -13.0, "B1855+09_dm_gp_gamma": 2.0,
         "gw_log10_A": -14.5, "gw_gamma": 13 / 3, "J1909-3744_red_noise_gamma": 2.0,
         "B1855+09_chrom_gp_log10_A": -14.0}
    p = tmp_path / "n.json"
    p.write_text(json.dumps(d))
    with pytest.warns(NoiseWarning, match=r"1 key\(s\) for B1855\+09 match no noise model.*chrom_gp_log10_A"):
        s = noise_from_json(p, "B1855+09", flag="f", nmodes=30)
    assert [(w.kind, w.value) for w in s.white] == [("T2EFAC", "430_ASP"), ("T2EQUAD", "430_ASP"),
                                                    ("TNEQ", "L-wide_PUPPI"), ("ECORR", "L-wide_PUPPI")]
    assert s.white[1].x == pytest.approx(0.1, rel=TOL_EXACT) and s.white[3].x == pytest.approx(10**-6.2 * 1e6)
    assert (s.red.log10_A, s.dm.gamma, s.gw.gamma) == (-13.8, 2.0, 13 / 3)


def test_term_selecting_no_toa_warns_once_or_raises():
    from jaxtiming.errors import NoiseError
    from jaxtiming.noise import NoiseSpec, NoiseWarning, WhiteTerm

    spec = NoiseSpec(white=(WhiteTerm("T2EFAC", "be", "X", 1.2, "a.par:3"),
                            WhiteTerm("T2EFAC", "be", "GONE", 1.2, "a.par:4"),
                            WhiteTerm("ECORR", "be", "ALSO_GONE", 1.0, "a.par:5")), source="a.par")
    with pytest.warns(NoiseWarning, match=r"PSR: 2 noise term\(s\) of a.par select no TOA: T2EFAC -be GONE "
                      r"\(a.par:4\); ECORR -be ALSO_GONE \(a.par:5\)"):
        _bind(spec, psr="PSR")
    with pytest.raises(NoiseError, match="select no TOA"):
        _bind(spec, psr="PSR", strict=True)


@pytest.mark.parametrize("kind,x,msg", [("T2EFAC", -1.0, "EFAC must be > 0"), ("TNEF", 0.0, "EFAC must be > 0"),
                                        ("ECORR", -0.1, "must be ≥ 0"), ("T2EQUAD", float("nan"), "not finite")])
def test_impossible_white_values_are_errors(kind, x, msg):
    from jaxtiming.errors import NoiseError
    from jaxtiming.noise import WhiteTerm

    with pytest.raises(NoiseError, match=f"b.par:7: {kind} -be X .*{msg}"):
        WhiteTerm(kind, "be", "X", x, "b.par:7")


def test_negative_efac_in_par_names_file_and_line(tmp_path):
    """A negative EFAC is refused where the par file is read (the reader checks noise terms), with
    file and line; a negative EFAC given to the noise model directly is refused there too."""
    from jaxtiming.errors import NoiseError, ParseError
    from jaxtiming.noise import WhiteTerm, noise_from_par

    par = tmp_path / "neg.par"
    par.write_text("PSRJ J0000+0000\nRAJ 01:00:00\nDECJ 10:00:00\nF0 100\nPEPOCH 55000\nT2EFAC -be X -2\n")
    with pytest.raises(ParseError, match=r"neg.par:6: T2EFAC -2 must be > 0"):
        noise_from_par(par)
    with pytest.raises(NoiseError, match="EFAC must be > 0"):
        WhiteTerm("T2EFAC", "be", "X", -2.0, "x.par:6")


def test_incomplete_power_law_is_an_error(tmp_path):
    from jaxtiming.errors import NoiseError
    from jaxtiming.noise import noise_from_par

    par = tmp_path / "rn.par"
    par.write_text("PSRJ J0000+0000\nRAJ 01:00:00\nDECJ 10:00:00\nF0 100\nPEPOCH 55000\nTNRedAmp -13\n")
    with pytest.raises(NoiseError, match="rn.par: TNRed noise needs both TNRedAmp and TNRedGam"):
        noise_from_par(par)


def test_white_sigma_equals_apply_noise(tmp_path):
    """The noise model's σ equals the loader's :func:`apply_par_white_noise` on mixed T2/TN terms
    (several lines on one TOA), so WLS and GLS weight the same white noise."""
    from jaxtiming.io.par import read_par
    from jaxtiming.io.tim import read_tim
    from jaxtiming.noise import apply_par_white_noise, build_noise_model, noise_from_par

    tim = tmp_path / "n.tim"
    tim.write_text("FORMAT 1\na 1400 55000.1 1.0 pks -g A -h X\nb 1400 55000.2 2.0 pks -g B -h X\n"
                   "c 1400 55000.3 3.0 pks -g C\nd 1400 55000.4 0.7 pks -g A\n")
    par = tmp_path / "n.par"
    par.write_text("PSRJ J0000+0000\nRAJ 00:00:00\nDECJ 00:00:00\nF0 100\nPEPOCH 55000\n"
                   "T2EQUAD -g A 2.0\nT2EFAC -g A 1.5\nT2EFAC -h X 1.1\nTNEF -g B 0.5\nTNEQ -g B -6\n"
                   "TNEQ -h X -7\nTNEF -h X 0.9\nECORR -g C 0.3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pf, tf = read_par(par), read_tim(tim)
        ref, _ = apply_par_white_noise(pf, tf)
        nm = build_noise_model(noise_from_par(pf), t_s=np.arange(4.0), sigma_s=tf.error_us * 1e-6,
                               flags=tf.flags, freq_mhz=tf.freq_mhz)
    assert np.allclose(nm.sigma_s(), ref.error_us * 1e-6, rtol=TOL_EXACT, atol=0)
