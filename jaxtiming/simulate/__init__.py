"""Synthetic TOAs: observing schedules, fake TOAs consistent with a par file, synthetic arrays
and the built-in pulsars of the paper (host side).

Modules: :mod:`~jaxtiming.simulate.schedule` (MJD grids), :mod:`~jaxtiming.simulate.fake` (TOAs
with zero residual plus white noise), :mod:`~jaxtiming.simulate.synthetic` (isotropic arrays),
:mod:`~jaxtiming.paper.builtin` and :mod:`~jaxtiming.paper.builtin_epochs` (J0437-4715 and
J1713+0747 as the paper observed them).
"""
