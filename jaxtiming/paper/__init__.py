"""`jaxtiming paper`: Ellis, McLaughlin & Verbiest (2012) reproduced end to end (tables,
figures, claims, a summary with the published numbers side by side).

Modules: ``config``, ``compute``, ``figures``, ``report`` and ``run`` (the command).  The paper's
published tables and its two pulsars as built-in data sets live in :mod:`jaxtiming.simulate`
(:mod:`~jaxtiming.simulate.ellis2012`, :mod:`~jaxtiming.simulate.builtin`), since every command's
``--pulsar`` uses them.  :func:`run_paper` is imported on
first use: the command line's parser reads :mod:`~jaxtiming.paper.config` for every command.
"""

__all__ = ["run_paper"]


def __getattr__(name):
    if name == "run_paper":
        # every command's parser imports jaxtiming.paper.config, which needs none of the run's imports
        # lazy: jaxtiming.paper.run costs 1.5 s to import (fits, predictions, Monte Carlo, astropy.coordinates)
        from jaxtiming.paper.run import run_paper

        return run_paper
    raise AttributeError(f"module 'jaxtiming.paper' has no attribute {name!r}")
