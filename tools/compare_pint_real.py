"""PINT 1.1.8 vs jaxtiming pre-fit residuals on real data (not a test; prints a table).

Usage::

    PYTHONPATH=. python tools/compare_pint_real.py pint OUT.npz [PSR ...]  # PINT → OUT.npz
    PYTHONPATH=. python tools/compare_pint_real.py ours OUT.npz     # compare ours with OUT.npz

Both codes use DE421 and the shared clock files.  Residuals are compared after removing each
code's (unweighted) mean; PINT's pulse numbers are its nearest integers, as are ours.
"""

import sys
import warnings

import numpy as np

D = "/work/shared/data"
NG9 = f"{D}/NANOGrav_9yv1"
ELL1_9YR = ("J1909-3744", "J1614-2230", "J0023+0923", "J0613-0200", "J1012+5307", "J1738+0333",
            "J1741+1351", "J1918-0642", "J1949+3106", "J2017+0603", "J2317+1439")
DD_9YR = ("J1640+2224", "B1855+09", "J1455-3330", "J1600-3053", "J1643-1224", "J1903+0327",
          "J1910+1256", "J2145-0750", "J2302+4442")
CASES = {n: (f"{NG9}/{n}_NANOGrav_9yv1.gls.par", f"{NG9}/{n}_NANOGrav_9yv1.tim") for n in ELL1_9YR + DD_9YR}
CASES["J1713+0747"] = (f"{D}/J1713+0747_NANOGrav_11yv0_short/J1713+0747_NANOGrav_11yv0_short.gls.par",
                       f"{D}/J1713+0747_NANOGrav_11yv0_short/J1713+0747_NANOGrav_11yv0_short.tim")


def run_pint(out):
    sys.path.insert(0, "tools")
    from pint_offline import setup

    setup()
    import pint.models
    import pint.residuals

    res = {}
    for name, (par, tim) in CASES.items():
        if len(sys.argv) > 3 and name not in sys.argv[3:]:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m, t = pint.models.get_model_and_toas(par, tim, ephem="DE421")
            r = pint.residuals.Residuals(t, m, subtract_mean=False).time_resids.to_value("s")
        res[f"{name}_r"] = np.asarray(r, dtype=np.float64)
        res[f"{name}_mjd"] = np.asarray(t.get_mjds().value, dtype=np.float64)
        res[f"{name}_freq"] = np.asarray(t.get_freqs().to_value("MHz"), dtype=np.float64)
        print(name, len(r), flush=True)
    np.savez_compressed(out, **res)


def run_ours(ref):
    from jaxtiming.pulsar import load_pulsar

    z = np.load(ref)
    print(f"{'pulsar':12s} {'binary':7s} {'N':>6s} {'rms ns':>8s} {'max ns':>8s}")
    for name, (par, tim) in CASES.items():
        if f"{name}_r" not in z:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            psr = load_pulsar(par, tim, clock_dir=f"{D}/clock", ephem="DE421")
        r = psr.residuals()
        rp = z[f"{name}_r"]
        # align by frequency, then MJD (TOAs may share an MJD).  PINT's get_mjds() differ from
        # the tim file's by the clock corrections (~30 µs) and, on MJD 56108 (the day after the
        # 2012 leap second), by frac × 1 s in its float MJD: a loose check only
        mo = np.asarray(psr.toas.mjd_int, float) + np.asarray(psr.toas.mjd_frac)
        io = np.lexsort((mo, np.asarray(psr.toas.freq_mhz)))
        ip = np.lexsort((z[f"{name}_mjd"], z[f"{name}_freq"]))
        assert len(io) == len(ip) and np.max(np.abs(mo[io] - z[f"{name}_mjd"][ip])) * 86400 < 1.0
        d = r[io] - rp[ip]
        d = (d - d.mean()) * 1e9
        print(f"{name:12s} {psr.spec.binary:7s} {len(d):6d} {np.sqrt(np.mean(d**2)):8.3f} "
              f"{np.max(np.abs(d)):8.3f}", flush=True)


if __name__ == "__main__":
    (run_pint if sys.argv[1] == "pint" else run_ours)(sys.argv[2])
