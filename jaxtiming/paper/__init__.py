"""`jaxtiming paper`: Ellis, McLaughlin & Verbiest (2012) reproduced end to end (tables,
figures, claims, a summary with the published numbers side by side).

Modules: ``tables`` (the published Tables 1 and 2), ``builtin`` and ``builtin_epochs`` (the paper's
two pulsars as built-in simulated data sets, used by every command's ``--pulsar``), ``config``,
``compute``, ``figures``, ``report`` and ``run`` (the command).  :func:`run_paper` is imported on
first use, so that ``--pulsar`` does not load the report's plotting stack.
"""

__all__ = ["run_paper"]


def __getattr__(name):
    if name == "run_paper":
        from jaxtiming.paper.run import run_paper

        return run_paper
    raise AttributeError(f"module 'jaxtiming.paper' has no attribute {name!r}")
