"""Write a pulsar's noise model as an enterprise/discovery noise dictionary (JSON).

The keys are the parameter names enterprise 3.x gives its standard signals, the format
:func:`jaxtiming.noise.noise_from_json` reads:

* ``{psr}_{backend}_efac`` — ``white_signals.MeasurementNoise(efac, log10_t2equad,
  selection=by_backend)``, variance efac² (σ² + 10^(2 log10_t2equad));
* ``{psr}_{backend}_log10_t2equad`` [log10 s] — the Tempo2 EQUAD, added *inside* the EFAC (the
  NANOGrav ``equad-BE`` convention);
* ``{psr}_{backend}_log10_tnequad`` [log10 s] — ``white_signals.TNEquadNoise``, added after the
  EFAC (TempoNest's TNEQ);
* ``{psr}_{backend}_log10_ecorr`` [log10 s] — ``white_signals.EcorrKernelNoise``;
* ``{psr}_red_noise_log10_A`` / ``{psr}_red_noise_gamma`` and ``{psr}_dm_gp_log10_A`` /
  ``_gamma`` — power laws P = A²/(12π²) f_yr^(γ−3) f^−γ (enterprise_extensions'
  ``red_noise_block`` / ``dm_noise_block`` names);
* ``gw_log10_A`` / ``gw_gamma`` — a common power-law process (:func:`jaxtiming.gwb.spectra.gw_entries`).

``backend`` is the value of one tim flag (NANOGrav's ``-f``).  Enterprise's ``by_backend``
selection uses ``Pulsar.backend_flags``, the first of the flags ``group``, ``g``, ``sys``,
``i``, ``f``, ``fe``+``be`` that a TOA has: the dictionary applies to enterprise as written
when the TOAs have none of the flags before the backend flag.  The white terms of every TOA of a backend
must be the same (one dictionary entry per backend); every backend gets an ``efac`` entry (1.0
where the model has none), so the dictionary names every parameter of a ``by_backend`` model.
A zero EQUAD or ECORR is written as no key (the same covariance).  The number of Fourier modes
is not part of the format: the caller records it (``inject --array`` writes it to
``injection.json``).

Host-side Python/numpy; no JAX transforms apply.
"""

from __future__ import annotations

import json
import math

import numpy as np

from jaxtiming.errors import JaxtimingError

__all__ = ["noise_dictionary", "noise_json_text"]


def _backend_flag(spec, default: str) -> str:
    flags = sorted({w.flag for w in spec.white})
    if len(flags) > 1:
        raise JaxtimingError(f"{spec.source or 'noise model'}: white-noise terms select TOAs by several tim flags "
                             f"({', '.join('-' + f for f in flags)}); an enterprise noise dictionary has one "
                             "backend flag")
    return flags[0] if flags else default


def noise_dictionary(psr: str, model, spec, flags, *, default_flag: str = "f") -> tuple[dict, str]:
    """The noise dictionary of one pulsar and the tim flag that names its backends.

    Parameters
    ----------
    psr : pulsar name (the keys' prefix).
    model : the :class:`~jaxtiming.noise.NoiseModel` bound to the pulsar's TOAs (its per-TOA
        EFAC, T2EQUAD and TNEQ are written, so several terms on one TOA are combined as the model
        combines them).
    spec : the :class:`~jaxtiming.noise.NoiseSpec` it was built from (ECORR terms, red and DM
        power laws).
    flags : the TOAs' tim flags (tuple of dict), in the model's TOA order.
    default_flag : the backend flag when the model has no white terms.
    """
    flag = _backend_flag(spec, default_flag)
    values = np.array([f.get(flag) for f in flags], dtype=object)
    missing = int(np.sum(values == None))                                   # noqa: E711 (element-wise)
    if missing:
        raise JaxtimingError(f"{psr}: {missing} TOA(s) have no -{flag} flag; an enterprise noise dictionary "
                             f"names backends by that flag")
    out = {}
    for b in dict.fromkeys(values.tolist()):                                 # backends in TOA order
        m = values == b
        vals = {}
        for name, arr in (("efac", model.efac), ("t2equad", model.t2equad_s), ("tnequad", model.tnequad_s)):
            a = np.asarray(arr)[m]
            if np.any(a != a[0]):
                raise JaxtimingError(f"{psr}: the {name.upper()} of the TOAs of -{flag} {b} differ "
                                     f"({a.min():g} to {a.max():g}); an enterprise noise dictionary has one "
                                     "value per backend")
            vals[name] = float(a[0])
        out[f"{psr}_{b}_efac"] = vals["efac"]
        for name in ("t2equad", "tnequad"):
            if vals[name] > 0:
                out[f"{psr}_{b}_log10_{name}"] = math.log10(vals[name])
    seen = set()
    for w in spec.white:
        if w.kind != "ECORR":
            continue
        if w.value in seen:
            raise JaxtimingError(f"{w.origin}: a second ECORR for -{w.flag} {w.value}; an enterprise noise "
                                 "dictionary has one per backend")
        seen.add(w.value)
        if w.x > 0:
            out[f"{psr}_{w.value}_log10_ecorr"] = math.log10(w.x * 1e-6)     # µs → log10 s
    for name, label in (("red", "red_noise"), ("dm", "dm_gp")):
        pl = getattr(spec, name)
        if pl is not None:
            out[f"{psr}_{label}_log10_A"] = float(pl.log10_A)
            out[f"{psr}_{label}_gamma"] = float(pl.gamma)
    return out, flag


def noise_json_text(dictionary: dict) -> str:
    """The dictionary as JSON text (keys in insertion order, floats as ``repr``: read back exactly)."""
    for k, v in dictionary.items():
        if not math.isfinite(v):
            raise JaxtimingError(f"noise dictionary: {k} = {v} is not finite")
    return json.dumps(dictionary, indent=1) + "\n"
