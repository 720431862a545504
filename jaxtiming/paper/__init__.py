"""`jaxtiming paper`: Ellis, McLaughlin & Verbiest (2012) reproduced end to end (tables,
figures, claims, a summary with the published numbers side by side)."""

from jaxtiming.paper.run import run_paper

__all__ = ["run_paper"]
