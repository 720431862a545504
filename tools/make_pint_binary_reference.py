"""Make the PINT 1.1.8 reference outputs of the binary-model tests (tests/data/pint_binary/).

For each case below (a par text), PINT makes fake barycentric (``@``) TOAs with
``pint.simulation.make_fake_toas_uniform`` (no noise: PINT's residuals are ~0), writes them as
a tempo2 tim text, reads that text back, and stores in ``tests/data/pint_binary/<case>.npz``:

* ``par``, ``tim``: the input texts (both codes read exactly these);
* ``tdb_int``, ``tdb_frac``: PINT's TDB of each TOA (its ``tdbld``) as integer and fractional
  MJD;
* ``delay_before_binary_s``: PINT's delays of the components before the binary
  (``model.delay(toas, cutoff_component=<binary>, include_last=False)``);
* ``binary_delay_s``: PINT's ``binarymodel_delay``;
* ``residual_s``: PINT's time residuals (``subtract_mean=False``).

Real data (``real_<pulsar>.npz``: PINT's pre-fit residuals ``residual_s`` and ``mjd`` of two
shared-data sets, DE421, the shared clock files): J1713+0747 (NANOGrav 11-yr excerpt, ecliptic
DDK: checks the KOM rotation) and J1640+2224 (NANOGrav 9-yr, DD with FD1–FD4 and JUMPs: checks
the delay order).  These need /work/shared/data.

Regenerate (needs pint-pulsar 1.1.8 and skyfield-data, no network)::

    cd <repository root>
    PYTHONPATH=. /work/main/.venv/bin/python tools/make_pint_binary_reference.py

F0 is a binary fraction (44474785/2**17 Hz, written out exactly) so that both codes hold the
same F0: a decimal F0 rounds to float64 by up to 1.3e-14 Hz here, a phase drift of up to
±1.2 ns over the span in float64 codes, which is not a property of the binary models.

The cases span several hundred orbits over three years: ELL1 (PB and FB0–FB2 forms), ELL1H
with H3 only, H3+H4 and H3+STIG, BT at e = 0.8, DDH at e = 0.3, and a DD case with DM, FD1–FD2
and a 1 ms JUMP whose residuals depend on where FD and JUMPs sit relative to the binary.
"""

import io
import os
import sys
import tempfile
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "data", "pint_binary")

HEAD = """PSR              FAKE
RAJ              19:09:47.4346749
DECJ             -37:44:14.46674
F0               339.31568145751953125
F1               -1.6148e-15
PEPOCH           55500
POSEPOCH         55500
DM               10.3912
EPHEM            DE421
UNITS            TDB
"""
ELL1_ORBIT = """A1               1.89799106
A1DOT            2.1e-14
TASC             55000.4123456789012
EPS1             1.23e-5
EPS2             -3.41e-5
EPS1DOT          0.02
EPS2DOT          -0.013
"""
CASES = {
    "ell1": HEAD + "BINARY ELL1\nPB 1.53344945124\nPBDOT 5.1e-13\n" + ELL1_ORBIT
    + "M2 0.2130\nSINI 0.99790\n",
    "ell1_fb": HEAD + "BINARY ELL1\nFB0 7.5477e-06\nFB1 -2.1e-20\nFB2 1.3e-30\n" + ELL1_ORBIT
    + "M2 0.2130\nSINI 0.99790\n",
    "ell1h_h3": HEAD + "BINARY ELL1H\nPB 1.53344945124\nPBDOT 5.1e-13\n" + ELL1_ORBIT + "H3 2.7e-7\n",
    "ell1h_h4": HEAD + "BINARY ELL1H\nPB 1.53344945124\nPBDOT 5.1e-13\n" + ELL1_ORBIT
    + "H3 2.7e-7\nH4 2.0e-7\n",
    "ell1h_stig": HEAD + "BINARY ELL1H\nPB 1.53344945124\nPBDOT 5.1e-13\n" + ELL1_ORBIT
    + "H3 2.7e-7\nSTIG 0.9\n",
    "bt": HEAD + """BINARY BT
PB               10.1234567891
PBDOT            -2.4e-12
A1               20.456789
A1DOT            1.3e-13
ECC              0.8
EDOT             1.1e-16
OM               120.5
OMDOT            2.3
T0               55012.3456789012345
GAMMA            0.0043
""",
    "ddh": HEAD + """BINARY DDH
PB               3.1234567891
PBDOT            -2.4e-12
A1               8.456789
A1DOT            1.3e-13
ECC              0.3
OM               40.5
OMDOT            4.3
T0               55002.3456789012345
GAMMA            0.0013
H3               1.5e-6
STIG             0.7
""",
    "dd_fd_jump": HEAD + """FD1              2.1e-5
FD2              -1.3e-5
BINARY DD
PB               2.0123456789
A1               50.123456
ECC              0.05
OM               210.0
T0               55001.1234567890123
M2               0.3
SINI             0.9
JUMP FREQ 700 900 1.0e-3
""",
}
SPAN_MJD = (55000.0, 56100.0)
NTOA = 1000
FREQS_MHZ = (800.0, 1400.0, 2000.0)


def make(name, par):
    import astropy.units as u
    import pint.models
    import pint.residuals
    import pint.toa
    from pint.simulation import make_fake_toas_uniform

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = pint.models.get_model(io.StringIO(par))
        t = make_fake_toas_uniform(SPAN_MJD[0], SPAN_MJD[1], NTOA, model,
                                   freq=np.array(FREQS_MHZ) * u.MHz, obs="@", error=1 * u.us,
                                   add_noise=False)
        with tempfile.TemporaryDirectory() as d:
            f = os.path.join(d, "fake.tim")
            t.write_TOA_file(f, format="tempo2")
            tim = open(f).read()
            toas = pint.toa.get_TOAs(f, model=model, ephem="DE421", planets=False)
        comp = [c for c in model.DelayComponent_list if c.category == "pulsar_system"][0]
        before = model.delay(toas, cutoff_component=type(comp).__name__, include_last=False)
        binary = model.binarymodel_delay(toas, None)
        res = pint.residuals.Residuals(toas, model, subtract_mean=False).time_resids
    tdb = np.asarray(toas.table["tdbld"], dtype=np.longdouble)
    ti = np.floor(tdb)
    np.savez_compressed(os.path.join(OUT, f"{name}.npz"), par=np.array(par), tim=np.array(tim),
                        tdb_int=ti.astype(np.int64), tdb_frac=(tdb - ti).astype(np.float64),
                        delay_before_binary_s=before.to_value("s").astype(np.float64),
                        binary_delay_s=binary.to_value("s").astype(np.float64),
                        residual_s=res.to_value("s").astype(np.float64))
    print(f"{name}: {len(tdb)} TOAs, |binary| ≤ {np.max(np.abs(binary.to_value('s'))):.3g} s, "
          f"PINT rms residual {np.std(res.to_value('s')):.2e} s", flush=True)


D = "/work/shared/data"
REAL = {
    "J1713+0747": (f"{D}/J1713+0747_NANOGrav_11yv0_short/J1713+0747_NANOGrav_11yv0_short.gls.par",
                   f"{D}/J1713+0747_NANOGrav_11yv0_short/J1713+0747_NANOGrav_11yv0_short.tim"),
    "J1640+2224": (f"{D}/NANOGrav_9yv1/J1640+2224_NANOGrav_9yv1.gls.par",
                   f"{D}/NANOGrav_9yv1/J1640+2224_NANOGrav_9yv1.tim"),
}


def make_real(name):
    import pint.models
    import pint.residuals

    par, tim = REAL[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m, t = pint.models.get_model_and_toas(par, tim, ephem="DE421")
        r = pint.residuals.Residuals(t, m, subtract_mean=False).time_resids.to_value("s")
    np.savez_compressed(os.path.join(OUT, f"real_{name}.npz"), residual_s=np.asarray(r, np.float64),
                        mjd=np.asarray(t.get_mjds().value, np.float64))
    print(f"real_{name}: {len(r)} TOAs", flush=True)


def main():
    sys.path.insert(0, HERE)
    from pint_offline import setup

    setup()
    os.makedirs(OUT, exist_ok=True)
    want = set(sys.argv[1:])
    for name, par in CASES.items():
        if not want or name in want:
            make(name, par)
    for name in REAL:
        if not want or f"real_{name}" in want:
            make_real(name)


if __name__ == "__main__":
    main()
