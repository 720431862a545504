"""Pulsar noise: white (EFAC/EQUAD), ECORR, red and DM Fourier-basis Gaussian processes.

Read a :class:`NoiseSpec` (:func:`noise_from_par`, :func:`noise_from_nanograv`,
:func:`noise_from_json`, :func:`noise_from_feather`), bind it to TOAs (:func:`noise_model_for`,
:func:`build_noise_model`, :func:`feather_noise_model`) into a :class:`NoiseModel`, fit with
:func:`jaxtiming.fit.fit` (``fitter="gls"``), draw with :func:`draw_noise`.  :func:`resolve_noise`
is the one rule that turns a source (``--noise``) into a spec; EFAC/EQUAD are applied to TOA
uncertainties only here (:func:`apply_par_white_noise`, :func:`apply_white_noise`).
"""

from jaxtiming.noise.ecorr import ECORR_DT_S, ECORR_NMIN, ecorr_epochs
from jaxtiming.noise.feather import feather_noise_model, noise_from_feather
from jaxtiming.noise.fourier import DM_REF_MHZ, chromatic_scale, powerlaw_prior, red_noise_basis
from jaxtiming.noise.inject import COMPONENT_IDS, draw_noise, inject_noise
from jaxtiming.noise.model import (
                                   DEFAULT_NMODES,
                                   NoiseModel,
                                   NoiseSpec,
                                   NoiseWarning,
                                   PowerLaw,
                                   WhiteTerm,
                                   build_noise_model,
                                   noise_model_for,
                                   stack_dm_rows,
                                   with_red_modes,
)
from jaxtiming.noise.readers import RNAMP_FACTOR, noise_from_json, noise_from_nanograv, noise_from_par, read_noise_file
from jaxtiming.noise.resolve import NOISE_SOURCES, resolve_noise
from jaxtiming.noise.white import (
    apply_dm_white_noise,
    apply_par_white_noise,
    apply_white_noise,
    white_arrays,
    white_sigma,
)

__all__ = ["ECORR_DT_S", "ECORR_NMIN", "ecorr_epochs", "DM_REF_MHZ", "chromatic_scale",
           "red_noise_basis", "powerlaw_prior", "COMPONENT_IDS", "draw_noise", "inject_noise",
           "DEFAULT_NMODES", "NoiseModel", "NoiseSpec", "NoiseWarning", "PowerLaw", "WhiteTerm",
           "build_noise_model", "noise_model_for", "RNAMP_FACTOR", "noise_from_json",
           "noise_from_nanograv", "noise_from_par", "white_arrays", "white_sigma", "read_noise_file",
           "resolve_noise", "NOISE_SOURCES", "apply_par_white_noise", "apply_white_noise",
           "noise_from_feather", "feather_noise_model", "apply_dm_white_noise", "stack_dm_rows",
           "with_red_modes"]
