"""One pulsar: par + tim → barycentred TOAs and the timing model, as an immutable :class:`Pulsar`.

:func:`load_pulsar` reads, clock-corrects and barycentres (host side, once) and builds the
``(params, data, spec)`` of the pure model functions; :class:`Pulsar` evaluates residuals and the
autodiff design matrix.  Fitting is :func:`jaxtiming.fit.fit`.
"""

from jaxtiming.pulsar.core import FITTABLE, FITTABLE_PREFIXED, Pulsar, is_fittable
from jaxtiming.pulsar.jumps import jump_masks, select_tim, with_flag_jumps
from jaxtiming.pulsar.load import (
    ECL_OBLIQUITY_ARCSEC,
    default_fit,
    dm_series_of,
    ecliptic_to_equatorial,
    f0_remainder,
    load_pulsar,
    toas_from_tim,
)

__all__ = ["Pulsar", "FITTABLE", "FITTABLE_PREFIXED", "is_fittable", "load_pulsar", "toas_from_tim",
           "default_fit", "dm_series_of", "ecliptic_to_equatorial", "f0_remainder", "ECL_OBLIQUITY_ARCSEC",
           "jump_masks", "select_tim", "with_flag_jumps"]
