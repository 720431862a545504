"""Feather column labels: a simulated file whose truth is known (jaxtiming's own design matrix of
B1855+09, a DD orbit with M2/SINI, columns shuffled) and the counts on the shared files (the
orbital labels' own checks: test_feather_orbit.py)."""

import dataclasses
import math
import os
import pathlib
import warnings

import numpy as np
import pytest

from jaxtiming.io.feather import FeatherPulsar, read_feather
from jaxtiming.release.feather_columns import THRESHOLDS, kind_of, label_columns

DATA = pathlib.Path(os.environ.get("JAXTIMING_SHARED", "/work/shared")) / "data"
NG9 = DATA / "NANOGrav_9yv1"
NG15 = DATA / "NANOGrav_15yv1_feather"
EPTA = DATA / "EPTA_DR2_feather"


@pytest.mark.skipif(not (NG9 / "B1855+09_NANOGrav_9yv1.tim").exists(), reason="NANOGrav 9-year files not present")
def test_labels_of_a_simulated_file():
    from jaxtiming.pulsar import load_pulsar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(NG9 / "B1855+09_NANOGrav_9yv1.gls.par", NG9 / "B1855+09_NANOGrav_9yv1.tim",
                         ephem="DE421")   # the simulated file needs only self-consistency
    # the design matrix in PINT's relative-phase form (what the files hold): without the TZR TOA's
    # own derivative, a constant row per column that the Offset absorbs
    psr = dataclasses.replace(psr, data={k: v for k, v in psr.data.items() if k != "tzr"})
    M = np.asarray(psr.design_matrix(), dtype=np.float64)
    names = list(psr.fit_names)
    rng = np.random.default_rng(1)
    perm = rng.permutation(len(names))
    t = psr.toas
    n = len(t)
    ra, dec = psr.params["RAJ"] * math.pi / 12, psr.params["DECJ"] * math.pi / 180
    pos = np.array([math.cos(dec) * math.cos(ra), math.cos(dec) * math.sin(ra), math.sin(dec)])
    planets = np.full((n, 9, 6), np.nan)
    planets[:, 2, :3] = t.ssb_obs_pos_ls                    # the observatory: jaxtiming's own position
    flags = {k: np.array([f.get(k, "") for f in psr.tim.flags]) for k in ("f", "fe", "be")}
    dmx = {k: {"DMXR1": psr.par.params[f"DMXR1_{k[4:]}"], "DMXR2": psr.par.params[f"DMXR2_{k[4:]}"]}
           for k in names if k.startswith("DMX_")}
    # barycentric ``toas``, as the shared files have them (their binary columns' phases fit ``toas``
    # as they are): TDB at the site + the Roemer delay r·n̂
    tdb = (np.asarray(t.tdb_int, dtype=np.float64) + np.asarray(t.tdb_frac)) * 86400.0 + t.ssb_obs_pos_ls @ pos
    # ``stoas`` the site arrival times (the tim file's MJDs, which the DMX windows are in); ``freqs``
    # the barycentric radio frequency f (1 − v·n̂/c), enterprise's psr.freqs, as the shared files
    site = (np.asarray(t.mjd_int, dtype=np.float64) + np.asarray(t.mjd_frac)) * 86400.0
    fbary = np.asarray(t.freq_mhz) * (1 - t.ssb_obs_vel_c @ pos)
    fp = FeatherPulsar(name=psr.name, toas_s=tdb, stoas_s=site, toaerrs_s=np.asarray(t.error_us) * 1e-6,
                       residuals_s=np.zeros(n), freqs_mhz=fbary, backend_flags=flags["f"],
                       flags=flags, Mmat=M[:, perm], sunssb=np.zeros((n, 6)), pos_t=np.tile(pos, (n, 1)),
                       planetssb=planets, pos=pos, dmx=dmx)
    labs = label_columns(fp)
    got = {names[perm[lab.index]]: lab for lab in labs}
    for truth, lab in got.items():
        if truth.startswith("JUMP"):
            assert lab.label.startswith("JUMP:"), (truth, lab)
            mask = M[:, names.index(truth)] != 0
            flag, value = lab.label[5:].split("=", 1)
            vals = fp.backend_flags if flag == "backend_flags" else fp.flags[flag]
            assert np.array_equal(vals == value, mask)
        elif truth in ("PB", "A1", "T0", "OM", "ECC", "M2", "SINI"):
            assert lab.label == truth, (truth, lab)            # the orbit read from the A1 column
            assert lab.kind in ("binary", "shapiro") and lab.quality <= THRESHOLDS[lab.kind]
        else:
            assert lab.label == truth, (truth, lab)
            assert lab.quality <= THRESHOLDS[kind_of(truth)]
    # every DMX window named (jaxtiming's DMX column carries the orbit's rate, 1 − dΔ_b/dt: q up to
    # B1855+09's v/c, 2πx/P_b = 5.4e-5)
    assert sum(lab.kind == "dmx" for lab in labs) == sum(k.startswith("DMX_") for k in names) > 50
    assert {"Offset", "F0", "F1", "RAJ", "DECJ", "PMRA", "PMDEC", "PX", "PB", "A1", "T0", "OM", "ECC", "M2",
            "SINI"} <= {lab.label for lab in labs}


def _counts(files):
    out = {}
    for f in files:
        for lab in label_columns(read_feather(f)):
            out[lab.kind] = out.get(lab.kind, 0) + 1
            assert lab.matched == (lab.quality <= THRESHOLDS.get(lab.kind, -1))
    return out


@pytest.mark.skipif(not EPTA.is_dir(), reason="shared Feather files not present")
def test_counts_two_files():
    c = _counts([NG15 / "v1p1_de440_pint_bipm2019-J0605+3757.feather", EPTA / "J1801-1417.feather"])
    # J0605+3757's DD orbit: PB, A1, ECC, T0, OM (before the orbital labels: 5 unmatched)
    assert c == {"offset": 2, "spin": 4, "astrometry": 8, "px": 2, "dmx": 26, "jump": 6, "dm": 3, "binary": 5}, c


@pytest.mark.slow
@pytest.mark.skipif(not EPTA.is_dir(), reason="shared Feather files not present")
def test_counts_all_shared_files():
    files = sorted(NG15.glob("*.feather")) + sorted(EPTA.glob("*.feather"))
    assert len(files) == 49
    c = _counts(files)
    # unmatched 242 before the orbital labels (NANOGrav 135, EPTA 107), 11 after (4, 7): the
    # astrometric near-misses of J1705-1903, J1751-2857, J0030+0451, J1022+1001 (q 5e-4 – 3e-2), and
    # J1022+1001's and J1713+0747's DDK/T2 KIN/KOM columns (not recognised)
    assert c == {"dmx": 2662, "jump": 613, "unmatched": 11, "astrometry": 188, "spin": 99, "dm": 56,
                 "offset": 49, "px": 47, "fd": 41, "binary": 200, "shapiro": 31}, c
