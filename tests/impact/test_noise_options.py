"""``impact --ecorr-dt SECONDS`` and ``--red-modes N``: the ECORR epoch width and the red-noise
mode count reach the noise model of every pulsar (Feather and par/tim), checked against counts
written by hand; a bad value is one line naming the option; the defaults are enterprise's."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import DATA
from jaxtiming.cli import main

pytest.importorskip("pyarrow")

NG15 = DATA / "NANOGrav_15yv1_feather"
#: the smallest NANOGrav 15-yr file (ECORR, no red noise) and the smallest with red noise and ECORR
SMALL = NG15 / "v1p1_de440_pint_bipm2019-J0605+3757.feather"
RED = NG15 / "v1p1_de440_pint_bipm2019-J2234+0611.feather"
#: an epoch width longer than any release's span (NANOGrav 15-yr: 16 yr = 5e8 s): one epoch per backend
ONE_EPOCH_DT = 1e10


def _need(*paths):
    for p in paths:
        if not p.exists():
            pytest.skip(f"shared data not found at {p}")


def _toy():
    """Nine TOAs of two backends at 4.5e9 s + the offsets below (spacings ≥ 0.05 s from every
    epoch width used, far above float64's 1e-6 s at 4.5e9 s)."""
    from jaxtiming.io.feather import FeatherPulsar

    off = np.array([0.0, 0.2, 0.4, 0.7, 0.9, 5.0, 5.5, 50.0, 100.0])
    be = np.array(["A", "B", "A", "B", "A", "A", "A", "B", "A"])
    n = len(off)
    nd = {"P_A_efac": 1.0, "P_A_log10_ecorr": -6.5, "P_B_log10_ecorr": -6.0,
          "P_red_noise_log10_A": -14.0, "P_red_noise_gamma": 4.0, "P_red_components": 5,
          "P_dm_gp_log10_A": -13.5, "P_dm_gp_gamma": 2.5, "P_dm_gp_components": 3}
    return FeatherPulsar(name="P", toas_s=4.5e9 + off, stoas_s=4.5e9 + off, toaerrs_s=np.full(n, 1e-6),
                         residuals_s=np.zeros(n), freqs_mhz=np.full(n, 1400.0), backend_flags=be, flags={},
                         Mmat=np.ones((n, 1)), sunssb=np.zeros((n, 6)), pos_t=np.tile([1.0, 0, 0], (n, 1)),
                         planetssb=np.zeros((n, 1, 6)), pos=np.array([1.0, 0, 0]), noisedict=nd)


def _epochs(nm):
    e = nm.ecorr_epoch
    return {frozenset(np.flatnonzero(e == k).tolist()) for k in range(len(nm.ecorr_s))}


def _width(nm, block):
    return sum(b - a for name, a, b in nm.blocks if name == block)


@pytest.mark.parametrize("dt, want", [
    # by hand: A at 0, .4, .9, 5, 5.5, 100 s; B at .2, .7, 50 s; an epoch holds TOAs < dt after its first
    (1.0, {frozenset({0, 2, 4}), frozenset({5, 6}), frozenset({1, 3})}),     # 100 s and 50 s alone: none
    (10.0, {frozenset({0, 2, 4, 5, 6}), frozenset({1, 3})}),
    (0.45, {frozenset({0, 2})}),                                             # .9; 5, 5.5; .2, .7 split
])
def test_ecorr_epoch_width_gives_the_hand_counted_epochs(dt, want):
    from jaxtiming.noise.feather import feather_noise_model

    nm = feather_noise_model(_toy(), ecorr_dt_s=dt)
    assert _epochs(nm) == want
    # each epoch's weight is its backend's ECORR² (A: 10^-6.5 s, B: 10^-6 s)
    for k, s in enumerate(nm.ecorr_s):
        be = _toy().backend_flags[np.flatnonzero(nm.ecorr_epoch == k)[0]]
        assert s == pytest.approx(10 ** (-6.5 if be == "A" else -6.0), rel=1e-15)


def test_red_modes_replace_the_red_count_only():
    from jaxtiming.noise.feather import feather_noise_model

    fp = _toy()
    nm = feather_noise_model(fp)
    assert (_width(nm, "red"), _width(nm, "dm")) == (2 * 5, 2 * 3)           # the dictionary's counts
    nm = feather_noise_model(fp, red_modes=7)
    assert (_width(nm, "red"), _width(nm, "dm")) == (2 * 7, 2 * 3)           # red over P_red_components
    nm = feather_noise_model(fp, ecorr_dt_s=1.0)
    assert len(nm.ecorr_s) == 3                                              # the default width is 1 s


def test_bad_epoch_width_is_refused():
    from jaxtiming.errors import NoiseError
    from jaxtiming.noise.feather import feather_noise_model

    for dt in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(NoiseError, match="ECORR epoch width"):
            feather_noise_model(_toy(), ecorr_dt_s=dt)


def _own_epoch_count(fp, dt):
    """ECORR epochs of a Feather pulsar counted here from its noise dictionary: per backend with a
    ``log10_ecorr`` key, TOAs in time order, an epoch holds those < dt after its first, ≥ 2 TOAs."""
    n = 0
    for be in sorted(set(fp.backend_flags.tolist())):
        if f"{fp.name}_{be}_log10_ecorr" not in fp.noisedict:
            continue
        t = np.sort(fp.toas_s[fp.backend_flags == be])
        start = 0
        for i in range(1, len(t) + 1):
            if i == len(t) or t[i] - t[start] >= dt:
                n += i - start >= 2
                start = i
    return n


def test_feather_options_reach_the_members_noise_models():
    """ImpactConfig → the members of ``impact --feather``: defaults 1 s epochs and 30 red modes
    (the NANOGrav files give no ``PSR_red_components``); ``ONE_EPOCH_DT`` gives one epoch per ECORR
    backend; ``red_modes=7`` a red block of 14 columns."""
    from jaxtiming.impact.feather import load_feather_members
    from jaxtiming.impact.run import ImpactConfig

    _need(RED)
    (m,) = load_feather_members(ImpactConfig(feather=[str(RED)]), log=lambda s: None)
    n_ecorr = sum(1 for k in m.fp.noisedict if k.endswith("_log10_ecorr"))
    assert n_ecorr >= 2 and _width(m.noise, "red") == 2 * 30
    assert len(m.noise.ecorr_s) == _own_epoch_count(m.fp, 1.0) > n_ecorr
    (w,) = load_feather_members(ImpactConfig(feather=[str(RED)], ecorr_dt_s=ONE_EPOCH_DT, red_modes=7),
                                log=lambda s: None)
    assert len(w.noise.ecorr_s) == n_ecorr and _width(w.noise, "red") == 2 * 7


def test_partim_options_reach_the_members_noise_models(shared_data):
    """load_array (``impact --array``) on the 9-yr B1855+09: its noise file has 4 ``jitter_q-``
    (ECORR) backends and red noise (30 modes by default)."""
    import warnings

    from jaxtiming.release import load_array

    d = shared_data / "NANOGrav_9yv1"
    kw = dict(noise_dir=d, ephem="DE421", clock_dir=shared_data / "clock", pulsars=("B1855+09",))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (m,) = load_array(d, **kw)
        (w,) = load_array(d, ecorr_dt_s=ONE_EPOCH_DT, red_modes=7, **kw)
    assert _width(m.noise, "red") == 60 and len(m.noise.ecorr_s) > 4
    assert _width(w.noise, "red") == 14 and len(w.noise.ecorr_s) == 4
    np.testing.assert_array_equal(w.noise.sigma_s(), m.noise.sigma_s())     # the white terms do not move


def test_cli_threads_the_options_into_the_config(monkeypatch, tmp_path):
    import jaxtiming.cli.impact as cli

    got = []
    monkeypatch.setattr(cli, "run_impact", lambda cfg, out, log: got.append(cfg))
    base = ["impact", "--feather", str(SMALL), "-o", str(tmp_path / "o")]
    assert main(base) in (0, None)
    assert main([*base, "--ecorr-dt", "10", "--red-modes", "60"]) in (0, None)
    assert (got[0].ecorr_dt_s, got[0].red_modes) == (1.0, None)
    assert (got[1].ecorr_dt_s, got[1].red_modes) == (10.0, 60)


@pytest.mark.parametrize("args, msg", [
    (["--red-modes", "0"], "--red-modes"),
    (["--red-modes", "2.5"], "--red-modes"),
    (["--ecorr-dt", "0"], "--ecorr-dt"),
    (["--ecorr-dt", "nan"], "--ecorr-dt"),
    (["--ecorr-dt", "-1"], "--ecorr-dt"),
])
def test_bad_option_values_are_one_line(args, msg, tmp_path, capsys):
    rc = main(["impact", "--feather", str(SMALL), "-o", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and msg in err[0], err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kw, msg", [({"red_modes": 0}, "red_modes (--red-modes)"),
                                     ({"red_modes": True}, "red_modes (--red-modes)"),
                                     ({"ecorr_dt_s": float("inf")}, "ecorr_dt_s (--ecorr-dt)")])
def test_bad_config_values(kw, msg):
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.impact.run import ImpactConfig

    with pytest.raises(JaxtimingError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        ImpactConfig(feather="x", **kw)


def test_report_states_the_rule_it_used(tmp_path):
    """README and summary.json of ``impact --feather`` with both options: the epoch width and mode
    count used are stated; with the defaults, enterprise's 1 s and the dictionary's count / 30."""
    from jaxtiming.impact.run import ImpactConfig, run_impact

    _need(SMALL)
    s = run_impact(ImpactConfig(feather=[str(SMALL)], realisations=0, n_bins=25, ecorr_dt_s=10.0, red_modes=60),
                   tmp_path / "o", log=lambda m: None)
    assert (s["config"]["ecorr_dt_s"], s["config"]["red_modes"]) == (10.0, 60)
    readme = (tmp_path / "o" / "README.md").read_text()
    assert "less than 10 s after the epoch's first TOA (`--ecorr-dt`; enterprise: 1 s)" in readme
    assert "N = 60 for every pulsar (`--red-modes`)" in readme
    s = run_impact(ImpactConfig(feather=[str(SMALL)], realisations=0, n_bins=25), tmp_path / "d", log=lambda m: None)
    readme = (tmp_path / "d" / "README.md").read_text()
    assert "less than 1 s after the epoch's first TOA, and an epoch of fewer than 2 TOAs gets no ECORR" in readme
    assert "`PSR_red_components`" in readme and "else 30" in readme
    # Feather: the published σ is the formal one, so every factor is 1 and nothing is listed apart
    assert s["understated"]["n_formal_differs"] == 0
    assert s["understated"]["n_by_background"] == sum(
        1 for r in s["pulsars"]["J0605+3757"].values() if r["understated"] > 1.5)
