"""The orbital column labels of a Feather file (jaxtiming.release.feather_orbit and
feather_columns), on files whose truth is known:

* synthetic files whose binary columns are jaxtiming's own binary delays differentiated by
  autodiff (``jax.jacfwd`` of :func:`jaxtiming.model.binary.binary_delay`: inverse timing,
  Shapiro, Kepler's equation — not the label's first-order shapes), in par-file units, shuffled;
* the NANOGrav 15-year files against the published 12.5-year par files of the same pulsars: the
  estimated PB (the files do not carry it) and the fitted binary parameters.
"""

import math
import os
import pathlib
import warnings

import jax
import numpy as np
import pytest

from jaxtiming.io.feather import FeatherPulsar
from jaxtiming.model.binary import binary_delay
from jaxtiming.release.feather_columns import THRESHOLDS, label_columns
from jaxtiming.release.feather_orbit import estimate_orbit

DATA = pathlib.Path(os.environ.get("JAXTIMING_SHARED", "/work/shared")) / "data"
NG15 = DATA / "NANOGrav_15yv1_feather"
NG12 = DATA / "NANOGrav_12yv4"
#: the PB estimate against the 12.5-yr par file: the two releases' PB differ by ≲ 1e-9 relative
#: (their σ ~ 1e-10); the estimate's own error, the columns' phase fitted over ~15 yr, is
#: ≲ 2e-7 (B1953+29, whose OMDOT the sinusoid's frequency includes); 1e-6 leaves a margin
PB_RTOL = 1e-6
#: the synthetic files' PB: the phase fitted to the A1 column alone, whose PBDOT, XDOT, e and
#: Shapiro terms it ignores, comes within 3e-8 (ELL1); plus, at small e, ω̇/n_b: the apsidal
#: advance is then one with the period (the fitted rate is n_b + ω̇)
PB_RTOL_SYNTHETIC = 1e-7
_ORBIT_EPOCH = {"ELL1": "TASC", "ELL1H": "TASC"}


def _times(n_epochs=160, span_yr=8.0, seed=3):
    """Barycentric times [s]: random epochs, 3 TOAs each hours apart (the short orbits' phases)."""
    rng = np.random.default_rng(seed)
    ep = np.sort(rng.uniform(0, span_yr * 365.25, n_epochs)) + 55000.0
    t = (np.repeat(ep, 3) + np.tile([0.0, 0.05, 0.11], n_epochs)) * 86400.0
    return t, np.tile([820.0, 1400.0, 1500.0], n_epochs)


def _synthetic(model, params, fit, *, seed=1, nharms=None):
    """A FeatherPulsar whose Mmat holds Offset, F0, F1 and the jacfwd columns of ``fit`` (par-file
    units: the epoch [day] through the time argument), shuffled; returns (fp, names per column)."""
    t, nu = _times()
    epoch = 55000.0 + 4 * 365.25
    ep_key = _ORBIT_EPOCH.get(model, "T0")

    def delay(p):
        tt = t - (epoch + p[ep_key]) * 86400.0
        return binary_delay(tt, {k: v for k, v in p.items() if k != ep_key}, model=model, nharms=nharms)

    p0 = {**params, ep_key: 0.0}
    J = jax.jacfwd(delay)({k: float(v) for k, v in p0.items()})
    tc = (t - t.mean()) / 86400.0
    cols = {"Offset": np.ones_like(t), "F0": tc, "F1": tc**2}
    cols.update({k: np.asarray(J[k]) for k in fit})
    names = list(cols)
    perm = np.random.default_rng(seed).permutation(len(names))
    M = np.stack([cols[names[i]] for i in perm], 1)
    n = len(t)
    fp = FeatherPulsar(name="JSYN", toas_s=t, stoas_s=t, toaerrs_s=np.full(n, 1e-6), residuals_s=np.zeros(n),
                       freqs_mhz=nu, backend_flags=np.array(["X"] * n), flags={}, Mmat=M, sunssb=np.zeros((n, 6)),
                       pos_t=np.tile([1.0, 0.0, 0.0], (n, 1)), planetssb=np.full((n, 9, 6), np.nan),
                       pos=np.array([1.0, 0.0, 0.0]))
    return fp, [names[i] for i in perm]


# model, parameters, the fitted binary parameters (their labels: XDOT is PINT's A1DOT)
CASES = {
    "ELL1": ("ELL1", {"PB": 16.3353, "A1": 11.0033, "EPS1": 5e-6, "EPS2": -3e-6, "XDOT": 1e-14, "PBDOT": 2e-12,
                      "M2": 0.3, "SINI": 0.95},
             ["PB", "A1", "TASC", "EPS1", "EPS2", "XDOT", "PBDOT", "M2", "SINI"]),
    "ELL1-FB": ("ELL1", {"FB0": 1 / (0.41663295 * 86400), "FB1": -3e-21, "A1": 0.059, "EPS1": 2e-6, "EPS2": 1e-6},
                ["FB0", "FB1", "A1", "TASC", "EPS1", "EPS2"]),
    "ELL1H-STIG": ("ELL1H", {"PB": 1.19851, "A1": 1.0914, "EPS1": 4e-6, "EPS2": 2e-6, "H3": 6e-7, "STIG": 0.6},
                   ["PB", "A1", "TASC", "EPS1", "EPS2", "H3", "STIG"]),
    "DD-low-e": ("DD", {"PB": 175.4607, "A1": 55.3297, "ECC": 7.97e-4, "OM": 50.73, "OMDOT": 0.02, "XDOT": 1e-14,
                        "M2": 0.4, "SINI": 0.97},
                 ["PB", "A1", "T0", "OM", "ECC", "OMDOT", "XDOT", "M2", "SINI"]),
    "DD-high-e": ("DD", {"PB": 95.174, "A1": 105.593, "ECC": 0.4367, "OM": 141.65, "OMDOT": 2.4e-4, "M2": 1.03,
                         "SINI": 0.97},
                  ["PB", "A1", "T0", "OM", "ECC", "OMDOT", "M2", "SINI"]),
}


#: the default run: one case per model family (ELL1, ELL1H, DD); the others under JAXTIMING_SLOW=1
DEFAULT_CASES = ("ELL1", "ELL1H-STIG", "DD-high-e")


@pytest.mark.parametrize("case", [c if c in DEFAULT_CASES else pytest.param(c, marks=pytest.mark.slow) for c in CASES])
def test_synthetic_orbit_labels(case):
    model, params, fit = CASES[case]
    fp, truth = _synthetic(model, params, fit)
    labs = label_columns(fp)
    for lab, name in zip(labs, truth):
        want = {"XDOT": "A1DOT"}.get(name, name)
        if name in ("Offset", "F0", "F1"):
            assert lab.kind not in ("binary", "shapiro"), (name, lab)
            continue
        assert lab.label == want, (case, name, lab)
        assert lab.quality <= THRESHOLDS[lab.kind]
    o = estimate_orbit(fp, [lab.index for lab in labs if lab.kind in ("binary", "shapiro", "unmatched")])
    pb = params["PB"] if "PB" in params else 1 / params["FB0"] / 86400
    omdot = params.get("OMDOT", 0.0) * math.pi / 180 / (365.25 * 86400)           # [rad/s]
    assert o.pb_day == pytest.approx(pb, rel=PB_RTOL_SYNTHETIC + abs(omdot) * pb * 86400 / (2 * math.pi))
    assert o.kepler == (case in ("DD-low-e", "DD-high-e"))
    if o.kepler:
        # the A1 column's inverse-timing terms, of relative size n_b x, alias into e
        assert o.ecc == pytest.approx(params["ECC"], abs=2 * 2 * math.pi / (pb * 86400) * params["A1"])


def test_no_orbit_without_a_unit_sinusoid():
    """An isolated pulsar: no orbit, no orbital label; two unit-amplitude sinusoids at unrelated
    periods (a TASC column whose scale is 1 by chance): the orbit is refused, not guessed."""
    model, params, fit = CASES["ELL1"]
    fp, truth = _synthetic(model, params, fit)
    iso = FeatherPulsar(**{**fp.__dict__, "Mmat": fp.Mmat[:, [truth.index(k) for k in ("Offset", "F0", "F1")]]})
    assert estimate_orbit(iso, [0, 1, 2]) is None
    assert all(lab.kind not in ("binary", "shapiro") for lab in label_columns(iso))
    other = np.sin(2 * math.pi * fp.toas_s / (3.7 * 86400) + 0.3)[:, None]
    two = FeatherPulsar(**{**fp.__dict__, "Mmat": np.hstack([fp.Mmat, other])})
    assert estimate_orbit(two, range(two.Mmat.shape[1])) is None
    assert all(lab.kind not in ("binary", "shapiro") for lab in label_columns(two))


# the NANOGrav 15-year files with a 12.5-year par file of the same binary model (NG15 J1853+1303
# is DD, its 12.5-year model ELL1H: left out); by default a small-e DD orbit (T0/OM by their
# scale, A1DOT) and an e = 0.13 one (Kepler's orbit, OMDOT, M2/SINI), all of them when slow
NG12_PAIRS = ("B1953+29", "J1946+3417")
NG12_ALL = ("B1855+09", "B1953+29", "J1125+7819", "J1738+0333", "J1741+1351", "J1910+1256", "J1946+3417",
            "J2017+0603", "J2033+1734", "J2043+1711", "J2214+3000", "J2229+2643", "J2234+0611", "J2302+4442")
_ALIAS = {"XDOT": "A1DOT", "E": "ECC"}
_ORBITAL = {"A1", "PB", "TASC", "T0", "OM", "ECC", "E", "EPS1", "EPS2", "EPS1DOT", "EPS2DOT", "XDOT", "A1DOT",
            "PBDOT", "OMDOT", "EDOT", "GAMMA", "H3", "H4", "STIG", "M2", "SINI", "FB0", "FB1", "KIN", "KOM"}


def _ng12_par(name):
    from jaxtiming.io.par import read_par

    for band in ("narrowband", "wideband"):
        p = sorted((NG12 / band / "par").glob(f"{name}_*.par"))
        if p:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return read_par(p[0])
    return None


def _check_against_ng12(names):
    from jaxtiming.io.feather import read_feather

    for name in names:
        par = _ng12_par(name)
        fp = read_feather(NG15 / f"v1p1_de440_pint_bipm2019-{name}.feather")
        labs = label_columns(fp)
        got = {lab.label for lab in labs if lab.kind in ("binary", "shapiro")}
        want = {_ALIAS.get(k, k) for k in par.fit if k in _ORBITAL}
        assert want <= got, (name, sorted(want - got))
        o = estimate_orbit(fp, [lab.index for lab in labs if lab.kind in ("binary", "shapiro", "unmatched")])
        pb = par.params["PB"] if "PB" in par.params else 1 / par.params["FB0"] / 86400
        assert o.pb_day == pytest.approx(pb, rel=PB_RTOL), name


@pytest.mark.skipif(not (NG15.is_dir() and NG12.is_dir()), reason="shared NANOGrav files not present")
def test_nanograv_15yr_orbits_against_the_12yr_par_files():
    _check_against_ng12(NG12_PAIRS)


@pytest.mark.slow
@pytest.mark.skipif(not (NG15.is_dir() and NG12.is_dir()), reason="shared NANOGrav files not present")
def test_nanograv_15yr_orbits_against_the_12yr_par_files_all():
    _check_against_ng12(NG12_ALL)
