"""Synthetic TOAs: observing schedules, fake TOAs consistent with a par file, synthetic arrays
and the built-in pulsars (host side).

Modules: :mod:`~jaxtiming.simulate.schedule` (MJD grids), :mod:`~jaxtiming.simulate.fake` (TOAs
with zero residual plus white noise), :mod:`~jaxtiming.simulate.synthetic` (isotropic arrays),
:mod:`~jaxtiming.simulate.ellis2012` (the published Tables 1 and 2 of Ellis et al. 2012),
:mod:`~jaxtiming.simulate.builtin` and :mod:`~jaxtiming.simulate.builtin_epochs` (J0437-4715 and
J1713+0747 as the paper observed them: every command's ``--pulsar``), :mod:`~jaxtiming.simulate.target`
(:func:`load_target`: a built-in pulsar or a par/tim pair, with the inputs' checksums).
"""

from jaxtiming.simulate.target import load_target, load_targets

__all__ = ["load_target", "load_targets"]
