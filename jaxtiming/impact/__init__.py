"""What a GW background does to every timing parameter of a real array (``jaxtiming impact``).

The release is loaded by :func:`jaxtiming.release.load_array` (pulsars, noise models, published
par files).

* :func:`predict_array` / :class:`PulsarImpact` — the exact prediction per pulsar and fit
  (WLS, GLS with the release noise, GLS with the background too), and
  :func:`cross_covariance` for the induced offsets of two pulsars (Hellings–Downs correlated);
* :func:`monte_carlo_check` — the array sweep (one shared plane-wave background per
  realisation, the release noise drawn exactly in parameter space) that checks the prediction;
* :mod:`jaxtiming.impact.vlbi` — timing against VLBI parallaxes (the paper's Table 3 for the
  array: per-pulsar limits and a joint one);
* :mod:`jaxtiming.impact.understated` — the rule of the *understated* headline (background-dominated
  rows only; rows whose GLS formal error differs from the published one by > 20 % listed apart);
* :func:`run_impact` / :class:`ImpactConfig` — the whole report (README, summary.json, CSV, figures).

Imports run one way: ``predict`` → ``montecarlo`` → ``understated`` → ``report`` → ``vlbi`` → ``run``.
"""

from jaxtiming.impact.predict import FITS, PulsarImpact, cross_covariance, ecliptic_jacobian, hd_matrix, predict_array

__all__ = ["FITS", "PulsarImpact", "cross_covariance", "ecliptic_jacobian",
           "hd_matrix", "predict_array"]
