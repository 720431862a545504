"""TOAs on the host: the :class:`Toas` container, observatories, clock chains, ephemerides and
barycentring (numpy/astropy/jplephem; nothing here is traced by JAX).

Modules: :mod:`~jaxtiming.toas.container` (``Toas``), :mod:`~jaxtiming.io.observatory` (site
table), :mod:`~jaxtiming.toas.clock` (tempo2 clock files and chains), :mod:`~jaxtiming.toas.ephemeris`
(JPL kernels), :mod:`~jaxtiming.toas.barycentre` (site UTC → TDB, SSB positions and velocities).
"""

from jaxtiming.toas.container import Toas

__all__ = ["Toas"]
