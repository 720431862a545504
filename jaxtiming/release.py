"""A data release in one call: every par/tim pair of a directory, checked, loaded and fitted.

:func:`find_pairs` pairs the files, :func:`check_release` reads every par file and refuses the
whole release at once (one message listing every pulsar) when a model is not supported or a
named ephemeris is missing — before any TOA is read or barycentred — and :func:`load_release`
loads, barycentres and fits each pulsar (one linearised weighted least-squares fit), returning
per pulsar its NTOA, pre/post-fit weighted rms (post-fit: the model re-evaluated at the fitted
values, as PINT's ``WLSFitter`` reports it), reduced χ² (of the linearised fit) and the warnings
it raised.

:func:`read_noise_file` reads the white-noise lines of a NANOGrav release ``PSR_noise.txt``
(``efac-<f>``, ``equad-<f>``) and :func:`apply_white_noise` scales the TOA uncertainties with
them.  ECORR (``jitter_q-``) and red-noise lines are read and reported, not applied: a WLS fit
has no place for correlated noise.

Host-side Python/numpy: no JAX transforms apply.
"""

from __future__ import annotations

import os
import pathlib
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from jaxtiming.errors import ModelError
from jaxtiming.pulsar import weighted_rms

__all__ = ["PulsarFiles", "ReleaseRow", "find_pairs", "check_release", "read_noise_file",
           "apply_white_noise", "load_release_pulsar", "load_release"]


@dataclass(frozen=True)
class PulsarFiles:
    """The files of one pulsar of a release."""

    stem: str
    par: pathlib.Path
    tim: pathlib.Path
    noise: pathlib.Path | None = None


@dataclass
class ReleaseRow:
    """One pulsar's line of the release table (wrms in µs)."""

    pulsar: str
    binary: str
    ntoa: int
    prefit_wrms_us: float
    postfit_wrms_us: float
    chi2_reduced: float
    dof: int
    nfit: int
    ephem: str
    noise: str
    seconds: float
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def find_pairs(directory, *, noise_dir=None) -> list[PulsarFiles]:
    """The par/tim pairs of ``directory`` (:func:`jaxtiming.io.array_spec.pair_files`: a file's stem
    is its name up to the first dot; ``STEM*.par`` pairs with the one ``STEM*.tim``; anything
    unpaired or ambiguous is one error naming the files), sorted by stem.  With ``noise_dir``, the
    noise file of a pulsar is ``noise_dir/PSR_noise.txt`` where PSR is the stem up to its first
    ``_`` (the NANOGrav layout); a missing one leaves that pulsar's uncertainties as they are (and
    says so in its warnings).
    """
    from jaxtiming.io.array_spec import pair_files

    out = []
    for s, par, tim in pair_files(directory):
        noise = None
        if noise_dir is not None:
            cand = pathlib.Path(noise_dir) / f"{s.split('_', 1)[0]}_noise.txt"
            noise = cand if cand.is_file() else None
        out.append(PulsarFiles(stem=s, par=par, tim=tim, noise=noise))
    return out


def check_release(files, *, ephem=None, warnings_out=None) -> list:
    """Read every par file and check that its model can be built, before any barycentring.

    Every unsupported ``BINARY`` and every named-but-missing ephemeris (when ``ephem`` is not
    given) is collected; one :class:`~jaxtiming.errors.ModelError` lists them all.

    Returns
    -------
    list of ParFile, in the order of ``files``.  The warnings raised while reading each par file
    are appended to ``warnings_out`` (one list of messages per file) when it is given, else
    re-issued.
    """
    from jaxtiming.io.par import read_par
    from jaxtiming.model.timing import SUPPORTED_BINARIES
    from jaxtiming.toas.ephemeris import EphemerisError, resolve_ephemeris_name

    pars, bad_binary, bad_ephem = [], [], []
    for f in files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            pars.append(read_par(os.fspath(f.par)))
        msgs = list(dict.fromkeys(str(w.message) for w in caught))
        if warnings_out is not None:
            warnings_out.append(msgs)
        else:
            for m in msgs:
                warnings.warn(m, stacklevel=2)
    for f, par in zip(files, pars):
        b = (par.binary or "").upper()
        if b and b not in SUPPORTED_BINARIES:
            bad_binary.append(f"{par.psr} ({f.par.name}: BINARY {par.binary})")
    if ephem is None:
        missing = {}
        for par in pars:
            try:
                resolve_ephemeris_name(par.ephem or "DE421")
            except EphemerisError:
                missing.setdefault(str(par.ephem).upper(), []).append(par.psr)
        bad_ephem = [f"EPHEM {e} ({len(v)}: {', '.join(v)})" for e, v in sorted(missing.items())]
    else:
        resolve_ephemeris_name(ephem)
    msg = []
    if bad_binary:
        msg.append(f"{len(bad_binary)} of {len(files)} pulsars have a binary model that is not supported "
                   f"(supported: {', '.join(SUPPORTED_BINARIES)}): {', '.join(bad_binary)}")
    if bad_ephem:
        msg.append(f"ephemerides named by the par files are not installed: {'; '.join(bad_ephem)} "
                   "(give the SPK kernel path, or an installed ephemeris explicitly, with ephem= / --ephem)")
    if msg:
        raise ModelError("; ".join(msg))
    return pars


def read_noise_file(path) -> dict:
    """The noise lines of a NANOGrav release ``PSR_noise.txt``.

    The file is read by :func:`jaxtiming.noise.noise_from_nanograv` (one reader of the format:
    its number, range, duplicate-key and character checks) and returned as plain dicts.

    Returns
    -------
    dict with ``efac`` {backend: EFAC}, ``equad_s`` {backend: EQUAD [s]} (the file holds
    log10 seconds), ``ecorr_s`` {backend: ECORR [s]} (``jitter_q-``, log10 s), ``red``
    {``log10_A``, ``gamma``} when present.  ``<backend>`` is the TOA's ``-f`` flag value.

    Raises
    ------
    ParseError
        ``file:line`` for a line that is not ``key value`` with a number in range, an unknown
        key, a key given twice, or one red-noise line without the other.
    """
    from jaxtiming.noise import noise_from_nanograv

    spec = noise_from_nanograv(path)
    out = {"efac": {}, "equad_s": {}, "ecorr_s": {}, "red": {}}
    slot = {"T2EFAC": ("efac", 1.0), "T2EQUAD": ("equad_s", 1e-6), "ECORR": ("ecorr_s", 1e-6)}  # µs → s
    for w in spec.white:
        name, scale = slot[w.kind]
        out[name][w.value] = w.x * scale
    if spec.red is not None:
        out["red"] = {"log10_A": spec.red.log10_A, "gamma": spec.red.gamma}
    return out


def apply_white_noise(tim, noise: dict, *, flag: str = "f", source=""):
    """The tim file with σ' = EFAC·√(σ² + EQUAD²) for each TOA whose ``-flag`` value has terms.

    This is Tempo2's T2EFAC/T2EQUAD convention and PINT's ``ScaleToaError``; enterprise's
    ``efac``/``log10_t2equad``.  Returns ``(tim, report)``: report lists the TOA count per
    backend, the backends of the file that select no TOA and the TOAs that no EFAC reaches.
    """
    sig = np.asarray(tim.error_us, dtype=np.float64).copy()
    vals = np.array([fl.get(flag, "") for fl in tim.flags], dtype=object)
    report = {"applied": {}, "unmatched": [], "no_efac": 0, "ecorr_backends": sorted(noise["ecorr_s"])}
    for be in sorted(set(noise["efac"]) | set(noise["equad_s"])):
        m = vals == be
        if not m.any():
            report["unmatched"].append(be)
            continue
        q = noise["equad_s"].get(be, 0.0) * 1e6
        sig[m] = noise["efac"].get(be, 1.0) * np.sqrt(sig[m] ** 2 + q**2)
        report["applied"][be] = int(m.sum())
    report["no_efac"] = int((~np.isin(vals, list(noise["efac"]))).sum())
    if report["unmatched"]:
        warnings.warn(f"{source}: noise terms select no TOA: {', '.join(report['unmatched'])}", stacklevel=2)
    if report["no_efac"]:
        warnings.warn(f"{source}: {report['no_efac']} TOAs have no EFAC term (-{flag} value not in the "
                      "noise file): their uncertainties are left unscaled", stacklevel=2)
    return replace(tim, error_us=sig), report


def load_release_pulsar(files: PulsarFiles, *, par=None, ephem=None, clock_dir=None):
    """Load one pulsar of a release (its noise file applied when it has one): a Pulsar."""
    from jaxtiming.io.tim import read_tim
    from jaxtiming.pulsar import load_pulsar

    tim = read_tim(os.fspath(files.tim))
    noise = None
    if files.noise is not None:
        noise = read_noise_file(files.noise)
        tim, _ = apply_white_noise(tim, noise, source=str(files.noise))
    psr = load_pulsar(par if par is not None else files.par, tim, ephem=ephem, clock_dir=clock_dir)
    return psr


def load_release(directory, *, noise_dir=None, ephem=None, clock_dir=None, fit: bool = True,
                 progress=None) -> list[ReleaseRow]:
    """Load, barycentre and fit every pulsar of ``directory`` (see :func:`find_pairs`).

    Parameters
    ----------
    directory : path
        The par/tim pairs.
    noise_dir : path, optional
        NANOGrav ``PSR_noise.txt`` files: EFAC/EQUAD applied to the TOA uncertainties.
    ephem : str or path, optional
        Ephemeris for every pulsar (an installed ``DEnnn`` or an SPK kernel path); default each
        par file's EPHEM (a missing one stops the release in :func:`check_release`).  A
        substitution is recorded in each row's ``ephem`` and warnings.
    clock_dir : path, optional
        tempo2 clock files (default ``$JAXTIMING_CLOCK_DIR``).
    fit : bool
        One linearised WLS fit of the par file's fitted parameters (else pre-fit only).
    progress : callable(done, total, name), optional

    Returns
    -------
    list of :class:`ReleaseRow`
    """
    files = find_pairs(directory, noise_dir=noise_dir)
    par_warnings = []
    pars = check_release(files, ephem=ephem, warnings_out=par_warnings)
    rows = []
    for i, (f, par, pw) in enumerate(zip(files, pars, par_warnings)):
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            psr = load_release_pulsar(f, par=par, ephem=ephem, clock_dir=clock_dir)
            res = psr.fit(iterations=1) if fit else None
        msgs = list(dict.fromkeys(pw + [str(w.message) for w in caught]))
        if noise_dir is not None and f.noise is None:
            msgs.append(f"no noise file {f.stem.split('_', 1)[0]}_noise.txt in {noise_dir}: "
                        "tim-file uncertainties used")
        sigma = psr.toas.error_us * 1e-6
        pre = res.prefit_wrms_us if res else weighted_rms(psr.residuals(), sigma) * 1e6
        # post-fit: the model re-evaluated at the fitted values (what PINT and Tempo2 report;
        # equal to the linearised r − MΔp unless the step is nonlinear, e.g. DDK's KIN)
        post = weighted_rms(res.refit_residuals_s, sigma) * 1e6 if res else float("nan")
        eph = psr.ephemeris
        rows.append(ReleaseRow(
            pulsar=psr.name, binary=par.binary or "none", ntoa=len(psr.toas), prefit_wrms_us=pre,
            postfit_wrms_us=post,
            chi2_reduced=res.chi2_reduced if res else float("nan"), dof=res.dof if res else 0,
            nfit=len(res.names) if res else 0,
            ephem=eph["used"] + (f" (replaces {eph['par']})" if eph.get("substituted") else ""),
            noise=str(f.noise.name) if f.noise else "", seconds=time.perf_counter() - t0, warnings=msgs))
        if progress is not None:
            progress(i + 1, len(files), psr.name)
    return rows
