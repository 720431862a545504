"""Make the PINT 1.1.8 GLS reference outputs stored under ``tests/data/pint_gls/``.

For B1855+09 and B1937+21 of the NANOGrav 9-year set (``/work/shared/data/NANOGrav_9yv1``) the
release's ``PSR_noise.txt`` is written into the par file as PINT noise lines (``EFAC -f be x``;
``EQUAD -f be 10^q·1e6`` µs, PINT's EQUAD is added before EFAC, Tempo2's T2EQUAD;
``ECORR -f be 10^j·1e6`` µs; ``TNREDAMP``, ``TNREDGAM``, ``TNREDC 30``), the model is moved to
equatorial coordinates (``as_ICRS``, as jaxtiming's loader does) and one linearised
``GLSFitter.fit_toas(maxiter=1)`` step is taken from the par file's values, with ``EPHEM DE421``
(the par files name DE430, which is not installed).

Stored per case (``<case>.npz``, compressed; cases in :data:`CASES`): the free parameter names, PINT's fitted offsets
Δp (new − old, in PINT's par-file units, computed in longdouble), formal errors, the post-fit χ²
(PINT's ``calc_chi2`` of the updated model), the pre-fit residuals [s], the scaled TOA σ [s], the
ECORR epoch index of every TOA (−1: in no epoch) with the ECORR weights [s²], the red-noise basis
weights [s²] and T_span [s], the file order of PINT's TOA table, the fit's wall time, and for the DM-GP case the DM
weights [s²] and PINT's basis scaling (1400 MHz/ν_bary)² per TOA.

Run (about a minute per pulsar)::

    PYTHONPATH=. python tools/make_pint_gls_reference.py /work/shared/data tests/data/pint_gls
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

NMODES = 30
#: (case, pulsar, extra par lines).  ``B1937+21_dmgp`` adds a power-law DM Gaussian process
#: (PINT ``PLDMNoise``) to check the DM basis scaling and weights: its log10 A = −13.5, γ = 2.5
#: are test inputs, not a noise estimate of this pulsar (the release models DM with DMX only).
CASES = (("B1855+09", "B1855+09", ()), ("B1937+21", "B1937+21", ()),
         ("B1937+21_dmgp", "B1937+21", ("TNDMAMP -13.5", "TNDMGAM 2.5", f"TNDMC {NMODES}")))


def offline_pint(clock_dir):
    """PINT without network, as /work/shared/reference/pint-offline.md prescribes (tools/pint_offline.py)."""
    import sys

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import pint_offline

    pint_offline.setup(str(clock_dir))


def noise_lines(noise_txt):
    """PINT par lines for a NANOGrav ``PSR_noise.txt``."""
    out = []
    for ln in Path(noise_txt).read_text().split("\n"):
        if not ln.strip():
            continue
        key, val = ln.split()
        v = float(val)
        if key.startswith("efac-"):
            out.append(f"EFAC -f {key[5:]} {v!r}")
        elif key.startswith("equad-"):
            out.append(f"EQUAD -f {key[6:]} {10.0**v * 1e6!r}")
        elif key.startswith("jitter_q-"):
            out.append(f"ECORR -f {key[9:]} {10.0**v * 1e6!r}")
        elif key == "RN-Amplitude":
            out.append(f"TNREDAMP {v!r}")
        elif key == "RN-spectral-index":
            out.append(f"TNREDGAM {v!r}")
        else:
            raise ValueError(f"{noise_txt}: unknown key {key}")
    if any(x.startswith("TNREDAMP") for x in out):
        out.append(f"TNREDC {NMODES}")
    return out


def one(case, psr, extra, data, outdir):
    import astropy.units as u
    import numpy as np
    import pint.fitter
    import pint.models
    import pint.toa

    d = Path(data) / "NANOGrav_9yv1"
    text = (d / f"{psr}_NANOGrav_9yv1.gls.par").read_text().rstrip("\n").split("\n")
    text = [t for t in text if not t.split()[:1] == ["EPHEM"]] + ["EPHEM DE421"]
    text += noise_lines(d / f"{psr}_noise.txt") + list(extra)
    par = Path(outdir) / f"_{case}.par"
    par.write_text("\n".join(text) + "\n")
    try:
        model = pint.models.get_model(str(par))
    finally:
        par.unlink()
    model = model.as_ICRS()
    toas = pint.toa.get_TOAs(str(d / f"{psr}_NANOGrav_9yv1.tim"), model=model, ephem="DE421",
                             planets=False)
    f = pint.fitter.GLSFitter(toas, model)
    r0 = f.resids.time_resids.to_value(u.s)
    free = list(model.free_params)
    old = {k: getattr(model, k).value for k in free}
    old_ld = {k: np.longdouble(getattr(model, k).value) for k in free}
    t0 = time.perf_counter()
    chi2 = f.fit_toas(maxiter=1)
    wall = time.perf_counter() - t0
    m = f.model
    dp = np.array([float(np.longdouble(getattr(m, k).value) - old_ld[k]) for k in free])
    err = np.array([getattr(m, k).uncertainty_value for k in free])
    U = model.components["EcorrNoise"].get_noise_basis(toas)
    J = model.components["EcorrNoise"].get_noise_weights(toas)
    ep = np.where(U.any(axis=1), U.argmax(axis=1), -1).astype(np.int32)
    rn = model.components.get("PLRedNoise")
    phi_rn = rn.get_noise_weights(toas) if rn is not None else np.zeros(0)
    dmn = model.components.get("PLDMNoise")
    extra_out = {}
    if dmn is not None:
        F0 = dmn.get_noise_basis(toas)
        from pint.models.noise_model import create_fourier_design_matrix
        t_, f_ = dmn.get_time_frequencies(toas)
        Fa = create_fourier_design_matrix(t_, f_)
        extra_out = {"dm_weight_s2": dmn.get_noise_weights(toas),
                     # (1400 MHz / ν)² per TOA: the least-squares ratio of the scaled basis to the plain one
                     "dm_scale": np.sum(F0 * Fa, axis=1) / np.sum(Fa * Fa, axis=1)}
    t = toas.get_tdb_seconds(dtype=np.float64)
    sig = model.scaled_toa_uncertainty(toas).to_value(u.s)
    out = Path(outdir) / f"{case}.npz"
    np.savez_compressed(out, names=np.array(free), dp=dp, err=err, chi2=float(chi2),
                        values=np.array([float(old[k]) for k in free]),
                        prefit_resid_s=r0, sigma_s=sig, ecorr_epoch=ep, ecorr_weight_s2=J,
                        rn_weight_s2=phi_rn, tspan_s=float(t.max() - t.min()),
                        toa_index=np.asarray(toas.table["index"], dtype=np.int32),
                        fit_wall_s=wall, ntoa=len(toas), pint_version=pint.__version__, **extra_out)
    print(f"{case}: {len(toas)} TOAs, {len(free)} free, chi2 {float(chi2):.6f}, fit {wall:.1f} s -> {out}")


def main(argv):
    """``DATA OUTDIR [CASE ...]`` (default: every case)."""
    data, outdir, only = Path(argv[0]), Path(argv[1]), set(argv[2:])
    outdir.mkdir(parents=True, exist_ok=True)
    offline_pint(data / "clock")
    for case, psr, extra in CASES:
        if not only or case in only:
            one(case, psr, extra, data, outdir)


if __name__ == "__main__":
    main(sys.argv[1:] or ["/work/shared/data", "tests/data/pint_gls"])
