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


#: The J1713+0747 11-year excerpt (PINT's own test data): par-file noise, converged fits.
J1713 = "J1713+0747_NANOGrav_11yv0_short"
#: DDK columns checked against PINT's own central finite differences at the par values.
J1713_FD_CHECK = ("PX", "PMRA", "PMDEC", "KIN", "KOM")
#: The columns replaced by finite differences in the corrected fits: PINT's analytic PX/PMRA/
#: PMDEC leave out the Kopeikin terms (KIN/KOM are complete: measured, within 1e-9 of ours).
J1713_FD = ("PX", "PMRA", "PMDEC")
#: Downhill runs: (label, maxiter, required_chi2_decrease).  "default" is
#: ``DownhillGLSFitter.fit_toas()`` as shipped (maxiter 10, Δχ² < 1e-2); "tight" stops at
#: Δχ² < 1e-6 (a remaining step of ~1e-3 σ).
J1713_RUNS = (("default", 10, 1e-2), ("tight", 40, 1e-6))
#: Plain Gauss–Newton continuations with PINT's own ``GLSState`` steps (full steps, no χ²
#: test: PINT's χ² scatters by up to ~4e-3 between trial models 1e-6 of a step apart, which
#: stops its downhill runs short of Δχ² < 1e-6): (label, run whose end it starts from, FD-corrected columns, most
#: steps).  They stop by jaxtiming's rule, every step below 1e-3 of its formal error.
J1713_GN = (("gn_fd", "tight", J1713_FD, 8), ("gn_analytic", "tight", (), 8))
J1713_GN_TOL = 1e-3


#: Largest TOA shift of a finite-difference step [s], per parameter.  1 µs (as
#: tools/make_pint_release_reference.py) for the near-linear PX/PMRA/PMDEC: PINT's phase rounds
#: at ~1e-11 s (measured: 10 ns steps leave 1.2e-3 of the column as noise), 1 µs leaves ~1e-5.
#: 0.1 µs for KIN/KOM: a 1 µs step is 4° of KIN (σ ≈ 3°), whose truncation error is 1.7 % of
#: the column (measured); 0.1 µs leaves ~2e-4 (truncation and rounding alike).
FD_SHIFT_S = {"PX": 1e-6, "PMRA": 1e-6, "PMDEC": 1e-6, "KIN": 1e-7, "KOM": 1e-7}


def _fd_column(model, toas, k, col):
    """Central finite difference of PINT's phase for parameter ``k``: −Δφ/(2h)/F0 (PINT's
    design-matrix sign and units); h makes the largest TOA shift ``FD_SHIFT_S[k]`` (from the
    analytic column ``col``), at most half the value (PX: DDK's distance 1/PX never changes
    sign).  Relative phase (no TZR term: it would add the TZR TOA's own derivative)."""
    rel_shift_s = FD_SHIFT_S[k]
    import copy

    import numpy as np

    h = rel_shift_s / float(np.max(np.abs(col)))
    v = float(getattr(model, k).value)
    if v != 0.0:
        h = min(h, 0.5 * abs(v))
    ph = []
    for s in (+1, -1):
        m = copy.deepcopy(model)
        getattr(m, k).value = v + s * h
        ph.append(m.phase(toas, abs_phase=False))
    d = (ph[0].int - ph[1].int).value.astype(np.longdouble) + (ph[0].frac - ph[1].frac).value
    return -np.asarray(d / (2 * h) / float(model.F0.value), dtype=np.float64)


def _patched_designmatrix(fdk):
    """PINT's ``TimingModel.designmatrix`` with the columns ``fdk`` replaced by :func:`_fd_column`."""
    import numpy as np
    from pint.models.timing_model import TimingModel

    orig = TimingModel.designmatrix

    def patched(self, toas, *a, **kw):
        M, cols, units = orig(self, toas, *a, **kw)
        M = np.array(M)
        for k in fdk:
            j = cols.index(k)
            M[:, j] = _fd_column(self, toas, k, M[:, j])
        return M, cols, units

    return orig, patched


def j1713_gn(data, outdir):
    """The :data:`J1713_GN` continuations, added to an existing ``J1713+0747.npz`` (its downhill
    runs give the starting points): per step the largest |step|/σ, PINT's χ² of the state; at
    the end the offsets from the par values, the formal errors and χ²."""
    import copy

    import numpy as np
    import pint.fitter
    import pint.logging
    import pint.models
    import pint.toa
    from pint.models.timing_model import TimingModel

    pint.logging.setup(level="WARNING")
    dest = Path(outdir) / "J1713+0747.npz"
    out = dict(np.load(dest))
    d = Path(data) / J1713
    model0 = pint.models.get_model(str(d / f"{J1713}.gls.par")).as_ICRS()
    toas = pint.toa.get_TOAs(str(d / f"{J1713}.tim"), model=model0, ephem="DE421", planets=False)
    free = list(model0.free_params)
    stored = [str(x) for x in out["names"]]
    assert sorted(free) == sorted(stored)
    old_ld = {k: np.longdouble(getattr(model0, k).value) for k in free}
    for label, start, fdk, nmax in J1713_GN:
        m = copy.deepcopy(model0)
        for k, v in zip(stored, out[f"{start}_dp"]):
            getattr(m, k).value = old_ld[k] + np.longdouble(v)
        orig, patched = _patched_designmatrix(fdk)
        TimingModel.designmatrix = patched
        try:
            f = pint.fitter.DownhillGLSFitter(toas, m)
            st = f.create_state()
            zmax, chi2s = [], []
            t0 = time.perf_counter()
            for i in range(nmax + 1):
                step = st.step
                err = np.sqrt(np.diag(st.parameter_covariance_matrix.matrix))
                n = len(st.params)
                z = np.abs(step[:n] / err[:n])
                zmax.append(float(z.max()))                   # column 0 is PINT's Offset
                chi2s.append(float(st.chi2))
                print(f"  {label} state {i}: chi2 {chi2s[-1]:.6f}, next step max {zmax[-1]:.2e} sigma "
                      f"({st.params[int(np.argmax(z))]})", flush=True)
                if zmax[-1] < J1713_GN_TOL or i == nmax:
                    break                                     # st: the last state, its step computed
                st = st.take_step(step, 1)
            wall = time.perf_counter() - t0
            # PINT's χ² along the last step at tiny λ: its scatter at a fixed model (λ = 0)
            lams = (0.0, 1e-9, 1e-8, 1e-7, 1e-6)
            out[f"{label}_chi2_tiny"] = np.array([[lam, float(st.take_step(step, lam).chi2)] for lam in lams])
        finally:
            TimingModel.designmatrix = orig
        params = list(st.params)
        mm = st.model
        out[f"{label}_dp"] = np.array([float(np.longdouble(getattr(mm, k).value) - old_ld[k]) for k in stored])
        out[f"{label}_err"] = np.array([err[params.index(k)] for k in stored])
        out[f"{label}_chi2"] = chi2s[-1]
        out[f"{label}_converged"] = zmax[-1] < J1713_GN_TOL
        out[f"{label}_zmax"] = np.array(zmax)
        out[f"{label}_chi2_path"] = np.array(chi2s)
        out[f"{label}_wall_s"] = wall
        print(f"{label}: {len(zmax)} states, max step/σ {[f'{x:.1e}' for x in zmax]}, chi2 {chi2s}, {wall:.0f} s",
              flush=True)
    np.savez_compressed(dest, **out)


def j1713(data, outdir):
    """PINT's DownhillGLSFitter on the J1713+0747 excerpt with the par file's own noise keys
    (T2EFAC, T2EQUAD, ECORR -f, RNAMP/RNIDX → PINT's PLRedNoise, 30 modes), ICRS (as_ICRS turns
    KOM too), DE421 (the par's own EPHEM).  Stores the noise model (per-TOA σ, ECORR epochs
    and weights, red-noise weights and basis columns), PINT's DDK column errors at the start,
    and per run of :data:`J1713_RUNS` the converged offsets, errors, χ², steps and χ² path."""
    import astropy.units as u
    import numpy as np
    import pint.fitter
    import pint.logging
    import pint.models
    import pint.residuals
    import pint.toa

    pint.logging.setup(level="WARNING")

    d = Path(data) / J1713
    model0 = pint.models.get_model(str(d / f"{J1713}.gls.par")).as_ICRS()
    toas = pint.toa.get_TOAs(str(d / f"{J1713}.tim"), model=model0, ephem="DE421", planets=False)
    free = list(model0.free_params)
    old_ld = {k: np.longdouble(getattr(model0, k).value) for k in free}
    out = {"names": np.array(free), "values": np.array([float(old_ld[k]) for k in free]),
           "ntoa": len(toas), "pint_version": pint.__version__,
           "toa_index": np.asarray(toas.table["index"], dtype=np.int32),
           "noise_components": np.array(sorted(c for c in model0.components if "Noise" in c or "Error" in c))}
    out["prefit_resid_s"] = pint.residuals.Residuals(toas, model0).time_resids.to_value(u.s)
    out["sigma_s"] = model0.scaled_toa_uncertainty(toas).to_value(u.s)
    U = model0.components["EcorrNoise"].get_noise_basis(toas)
    out["ecorr_epoch"] = np.where(U.any(axis=1), U.argmax(axis=1), -1).astype(np.int32)
    out["ecorr_weight_s2"] = model0.components["EcorrNoise"].get_noise_weights(toas)
    rn = model0.components["PLRedNoise"]
    out["rn_weight_s2"] = rn.get_noise_weights(toas)
    Frn = rn.get_noise_basis(toas)
    out["rn_basis_cols"] = np.array([0, 1, Frn.shape[1] - 2, Frn.shape[1] - 1])
    out["rn_basis"] = Frn[:, out["rn_basis_cols"]]
    t = toas.get_tdb_seconds(dtype=np.float64)
    out["tspan_s"] = float(t.max() - t.min())
    out["rn_plc"] = np.array([float(x) for x in rn.get_plc_vals()[:3]])       # A, γ, modes
    for label, maxiter, dchi2 in J1713_RUNS:
        path = []
        orig_step = pint.fitter.GLSState.take_step

        def counted(self, step, lambda_=1):
            new = orig_step(self, step, lambda_)
            path.append((lambda_, float(new.chi2)))
            return new

        pint.fitter.GLSState.take_step = counted
        try:
            import copy

            f = pint.fitter.DownhillGLSFitter(toas, copy.deepcopy(model0))
            t0 = time.perf_counter()
            ok = f.fit_toas(maxiter=maxiter, required_chi2_decrease=dchi2)
            wall = time.perf_counter() - t0
        finally:
            pint.fitter.GLSState.take_step = orig_step
        m = f.model
        out[f"{label}_dp"] = np.array([float(np.longdouble(getattr(m, k).value) - old_ld[k]) for k in free])
        out[f"{label}_err"] = np.array([getattr(m, k).uncertainty_value for k in free])
        out[f"{label}_chi2"] = float(f.resids.chi2)
        out[f"{label}_converged"] = bool(ok)
        out[f"{label}_path"] = np.array(path)            # (steps tried, 2): λ, χ² of the trial model
        out[f"{label}_settings"] = np.array([maxiter, dchi2])
        out[f"{label}_wall_s"] = wall
        print(f"{label}: converged {ok}, {len(path)} trial steps, chi2 {float(f.resids.chi2):.6f}, {wall:.1f} s",
              flush=True)
    # PINT's analytic DDK columns against its own finite differences at the start values (after
    # the fits: evaluating shifted models updates per-TOA caches that the fits would then see)
    M, cols, _ = model0.designmatrix(toas)
    out["fd_names"] = np.array(J1713_FD_CHECK)
    out["design_analytic"] = np.stack([M[:, cols.index(k)] for k in J1713_FD_CHECK], axis=1)
    out["design_fd"] = np.stack([_fd_column(model0, toas, k, M[:, cols.index(k)]) for k in J1713_FD_CHECK],
                                axis=1)

    dest = Path(outdir) / "J1713+0747.npz"
    np.savez_compressed(dest, **out)
    print(f"J1713+0747: {len(toas)} TOAs, {len(free)} free -> {dest}")


def main(argv):
    """``DATA OUTDIR [CASE ...]`` (default: every case; ``J1713+0747`` is the excerpt)."""
    data, outdir, only = Path(argv[0]), Path(argv[1]), set(argv[2:])
    outdir.mkdir(parents=True, exist_ok=True)
    offline_pint(data / "clock")
    for case, psr, extra in CASES:
        if not only or case in only:
            one(case, psr, extra, data, outdir)
    if not only or "J1713+0747" in only:
        j1713(data, outdir)
    if not only or "J1713+0747" in only or "J1713+0747_gn" in only:
        j1713_gn(data, outdir)


if __name__ == "__main__":
    main(sys.argv[1:] or ["/work/shared/data", "tests/data/pint_gls"])
