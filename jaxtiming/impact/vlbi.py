"""The paper's Table 3 for a whole array: timing parallaxes against VLBI ones, under the background.

Ellis, McLaughlin & Verbiest (2012, Sect. 4.3) bound the background from one pulsar whose timing
parallax π_T disagrees with its VLBI parallax π_V: the background spreads the fitted parallax, and
an amplitude large enough makes a disagreement like the one seen likely.  Here that is done for
every pulsar of a release with a VLBI parallax (:func:`jaxtiming.io.vlbi.read_vlbi`), from the
release's exact prediction (:mod:`jaxtiming.impact.predict`), and once more jointly.

Per pulsar (parallaxes in mas; the VLBI error σ_V is the one on the side of the timing value,
:meth:`~jaxtiming.io.vlbi.VlbiParallax.error_towards`, as the paper does):

* ``px_gwb_spread`` s(A) — the standard deviation of the offset the background induces in the
  published (GLS) fit's PX at the report's amplitude A (``_lo``/``_hi``: at the ends of its
  interval); s(A)² = A² s₁², s₁² the predicted variance per unit amplitude² (a fixed spectral shape);
* ``delta_without`` = (π_T − π_V)/√(σ_T² + σ_V²), ``delta_with`` = (π_T − π_V)/√(σ_T² + σ_V² + s(A)²),
  σ_T the published uncertainty (signed differences in units of the combined error, in quadrature);
* ``limit_95_wls``/``limit_95_gls`` — the paper's own rule (:func:`pulsar_limit`): the fitted PX
  ~ N(π_T, σ_f² + A² s₁²) with σ_f the fit's formal error and the truth the published value; the
  limit is the smallest A where P(Δ > 2) reaches 95 %, Δ = |π_V − π_fit|/(σ_V + σ_f) (errors summed,
  as the paper; :func:`jaxtiming.predict.delta_exceedance_probability` is the same formula).
  0.0: the rule is met already at A = 0 (the difference alone is beyond 2 summed errors);
  None: never reached below 1e-8.

Jointly (:func:`joint_limit`): the differences d_i = π_T,i − π_V,i are independent,
d_i ~ N(0, σ_T,i² + σ_V,i² + A² s₁,i²) (GLS fit).  Independence is an approximation: the
background's common (earth) term correlates two pulsars' parallax offsets (Hellings–Downs,
:func:`jaxtiming.impact.predict.cross_covariance`), which this ignores.  At the measured amplitude
the spreads are far below the errors and it does not matter; near the joint limit, where they
are comparable, the limit is approximate to that extent.  The log-likelihood of A is exact; the
posterior under a prior uniform in A on [0, ``a_max``] (1e-11) is integrated by composite
Gauss–Legendre quadrature
(:data:`GL_NODES` nodes per panel; one linear panel [0, a₀] with a₀ = 1e-4 of the smallest scale
√((σ_T² + σ_V²)/s₁²), then :data:`PANELS_PER_DECADE` panels per decade in ln A up to ``a_max``),
and its error is bounded by the difference from the rule with half the nodes (``quadrature_error``,
in posterior probability).  The 95 % upper limit is the posterior's 95 % quantile (bisection
inside its panel, 60 steps), ``ng15_percentile`` the posterior CDF at the report's amplitude, and
``likelihood_ratio`` = L(A)/L(0) how much the parallaxes alone favour (> 1) or disfavour (< 1)
that amplitude over none.

The astrometric sensitivity (:func:`sensitivity_rows`, :func:`expected_limits`): a release that
fits PX but gives no value for it (a Feather release: ``published_value`` NaN, the published error
the GLS formal error of the file's own model, :mod:`jaxtiming.impact.feather`) has no timing
parallax to compare, so no Δ and no per-pulsar limit.  What its errors allow is stated instead:
per pulsar σ_T, σ_V, s(A), s(A)/√(σ_T² + σ_V²) and ``amplitude_equal_spread`` A_eq =
√(σ_T² + σ_V²)/s₁, where the background's spread equals the combined error; jointly the
distribution of the joint 95 % upper limit over differences drawn as d_i ~ N(0, σ_T² + σ_V² +
A² s₁²) at A = 0 and at the report's amplitude.  Rows with a value are compared as above; a
release may hold both kinds.
"""

from __future__ import annotations

import math
import pathlib
import warnings

import numpy as np
from scipy.optimize import brentq
from scipy.special import erfc

from jaxtiming.impact.report import write_csv
from jaxtiming.io.output import save_figure
from jaxtiming.io.vlbi import read_vlbi

__all__ = ["delta_probability", "pulsar_limit", "pulsar_rows", "sensitivity_rows", "log_likelihood",
           "joint_limit", "expected_limits", "vlbi_report", "read_vlbi", "GL_NODES", "PANELS_PER_DECADE",
           "A_MAX", "VLBI_CSV", "SENSITIVITY_CSV", "SENSITIVITY_DRAWS"]

#: Gauss–Legendre nodes per quadrature panel, and panels per decade of amplitude
GL_NODES = 20
PANELS_PER_DECADE = 4
#: the upper end of the uniform prior on A
A_MAX = 1e-11
#: where the report writes the per-pulsar table, and that of the pulsars without a timing value
VLBI_CSV = "vlbi_parallaxes.csv"
SENSITIVITY_CSV = "vlbi_sensitivity.csv"
#: draws of the expected joint limit (:func:`expected_limits`)
SENSITIVITY_DRAWS = 1000
#: the per-pulsar limit's search range in A
LIMIT_RANGE = (1e-20, 1e-8)


# --------------------------------------------------------------------------- one pulsar

def delta_probability(amplitude, px_timing, sigma_f, s1, px_vlbi, sigma_vlbi, threshold=2.0):
    """P(Δ > threshold), Δ = |π_V − π_fit|/(σ_V + σ_f), π_fit ~ N(π_T, σ_f² + A² s₁²) (numpy)."""
    A = np.asarray(amplitude, dtype=float)
    s = np.sqrt(sigma_f**2 + (A * s1) ** 2)
    c = threshold * (sigma_vlbi + sigma_f)
    mu = px_vlbi - px_timing
    z = math.sqrt(2.0) * s
    return 0.5 * erfc((c - mu) / z) + 0.5 * erfc((c + mu) / z)


def pulsar_limit(px_timing, sigma_f, s1, px_vlbi, err_plus, err_minus, *, level=0.95, threshold=2.0,
                 lo=LIMIT_RANGE[0], hi=LIMIT_RANGE[1]):
    """The paper's per-pulsar limit from plain numbers: π_T (the truth), σ_f (the fit's formal
    error), s₁ (the background's PX spread per unit amplitude), π_V and its two errors (σ_V the one
    on π_T's side) — all in the same unit.  The first A in [lo, hi] where P(Δ > threshold) reaches
    ``level`` (a 801-point scan in ln A, then Brent's method to 1e-12 in ln A); 0.0 when it is
    reached at ``lo`` already, None when never."""
    if not (s1 > 0 and sigma_f > 0):
        return None
    sv = err_plus if px_timing > px_vlbi else err_minus

    def f(la):
        return float(delta_probability(math.exp(la), px_timing, sigma_f, s1, px_vlbi, sv, threshold)) - level

    x = np.linspace(math.log(lo), math.log(hi), 801)
    p = delta_probability(np.exp(x), px_timing, sigma_f, s1, px_vlbi, sv, threshold) - level
    idx = np.flatnonzero(p >= 0)
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return 0.0
    return float(math.exp(brentq(f, x[i - 1], x[i], xtol=1e-12, rtol=1e-14)))


def _f(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _classify(impacts, table):
    """Per VLBI row: (name, VLBI row, impact, PX index, kind); kind "value" (a fitted PX with a
    published value and uncertainty), "sensitivity" (a fitted PX with an uncertainty but no value),
    else the reason the row is skipped (impact and index None where there are none)."""
    by_name = {p.name: p for p in impacts}
    for name, v in table.items():
        p = by_name.get(name)
        at = f" (line {v.line})" if v.line is not None else ""
        if p is None:
            yield name, v, None, None, "not in the release" + at
        elif "PX" not in p.names:
            yield name, v, None, None, "PX not fitted in the release" + at
        else:
            j = p.names.index("PX")
            pt, pe = float(p.published_value[j]), float(p.published_error[j])
            if not (math.isfinite(pe) and pe > 0):
                yield name, v, p, j, "the par file has no PX with an uncertainty" + at
            else:
                yield name, v, p, j, "value" if math.isfinite(pt) else "sensitivity"


def pulsar_rows(impacts, table, *, amplitude, interval, source=""):
    """(rows, skipped): one row per release pulsar with a VLBI parallax and a fitted, published
    PX (module notes); ``skipped`` {pulsar: reason} for the VLBI rows that are not used (not in the
    release, PX not fitted or without an uncertainty), with one warning naming them all.  A pulsar
    whose PX has an uncertainty but no value (a Feather release) is neither: it is
    :func:`sensitivity_rows`'s."""
    rows, skipped = [], {}
    lo, hi = interval
    for name, v, p, j, kind in _classify(impacts, table):
        if kind == "sensitivity":
            continue
        if kind != "value":
            skipped[name] = kind
            continue
        pt, pe = float(p.published_value[j]), float(p.published_error[j])
        sv = v.error_towards(pt)
        s1 = {f: math.sqrt(float(p.gwb_var(f, 1.0)[j])) for f in ("wls", "gls")}
        fe = {f: float(p.formal_error[f][j]) for f in ("wls", "gls")}
        d = pt - v.px_mas
        base = pe**2 + sv**2
        rows.append({
            "pulsar": name, "px_timing": pt, "px_timing_err": pe, "px_formal_err_gls": fe["gls"],
            "px_formal_err_wls": fe["wls"], "px_vlbi": v.px_mas, "px_vlbi_err_plus": v.err_plus_mas,
            "px_vlbi_err_minus": v.err_minus_mas, "px_vlbi_err_used": sv,
            "px_gwb_spread": amplitude * s1["gls"], "px_gwb_spread_lo": lo * s1["gls"],
            "px_gwb_spread_hi": hi * s1["gls"], "px_gwb_spread_wls": amplitude * s1["wls"],
            "px_gwb_spread_per_amplitude": s1["gls"],
            "delta_without": d / math.sqrt(base), "delta_with": d / math.sqrt(base + (amplitude * s1["gls"]) ** 2),
            "delta_with_lo": d / math.sqrt(base + (lo * s1["gls"]) ** 2),
            "delta_with_hi": d / math.sqrt(base + (hi * s1["gls"]) ** 2),
            **{f"limit_95_{f}": _f(pulsar_limit(pt, fe[f], s1[f], v.px_mas, v.err_plus_mas, v.err_minus_mas))
               for f in ("wls", "gls")},
            "vlbi_source": v.source,
        })
    if skipped:
        warnings.warn(f"{source or 'VLBI table'}: {len(skipped)} VLBI row(s) skipped: "
                      + "; ".join(f"{k}: {r}" for k, r in skipped.items()), UserWarning, stacklevel=2)
    return rows, skipped


def sensitivity_rows(impacts, table, *, amplitude, interval):
    """One row per release pulsar with a VLBI parallax and a fitted PX that has an uncertainty but
    no value (module notes; the others are :func:`pulsar_rows`'s, and it warns about those it skips).

    σ_T (``px_timing_err``) is the published error: for a Feather release the GLS formal error of
    the file's own model, in PINT's unit of the PX column, mas.  σ_V (``px_vlbi_err_used``) is the
    larger of the VLBI's two errors: the side it is taken on (:meth:`~jaxtiming.io.vlbi.VlbiParallax
    .error_towards`) is that of a timing value there is not, and the larger one never makes the
    combined error, and so the sensitivity stated, better than either side would.  s₁ is the GLS
    fit's (the published one); ``amplitude_equal_spread`` A_eq = √(σ_T² + σ_V²)/s₁ (None where the
    background does not reach the PX, s₁ = 0)."""
    rows = []
    lo, hi = interval
    for name, v, p, j, kind in _classify(impacts, table):
        if kind != "sensitivity":
            continue
        pe = float(p.published_error[j])
        sv = max(v.err_plus_mas, v.err_minus_mas)
        s1 = math.sqrt(float(p.gwb_var("gls", 1.0)[j]))
        comb = math.hypot(pe, sv)
        rows.append({
            "pulsar": name, "px_timing_err": pe, "px_vlbi": v.px_mas, "px_vlbi_err_plus": v.err_plus_mas,
            "px_vlbi_err_minus": v.err_minus_mas, "px_vlbi_err_used": sv,
            "px_gwb_spread": amplitude * s1, "px_gwb_spread_lo": lo * s1, "px_gwb_spread_hi": hi * s1,
            "spread_over_error": amplitude * s1 / comb, "amplitude_equal_spread": comb / s1 if s1 > 0 else None,
            "px_gwb_spread_per_amplitude": s1, "vlbi_source": v.source,
        })
    return rows


# --------------------------------------------------------------------------- jointly

def log_likelihood(amplitudes, d, var0, g):
    """ln L(A) of independent d_i ~ N(0, var0_i + A² g_i), exact; ``amplitudes`` (..., M) and ``d``
    (..., N) broadcast over the leading axes (a batch of trials), ``var0``/``g`` (N,).  Returns (..., M)."""
    A = np.asarray(amplitudes, dtype=float)[..., None]
    d = np.asarray(d, dtype=float)[..., None, :]
    v = np.asarray(var0, dtype=float) + A**2 * np.asarray(g, dtype=float)
    return -0.5 * np.sum(d**2 / v + np.log(2.0 * math.pi * v), axis=-1)


class _Panels:
    """The composite Gauss–Legendre rule of the module notes for one (var0, g)."""

    def __init__(self, var0, g, a_max, n):
        scales = np.sqrt(var0[g > 0] / g[g > 0])
        a0 = min(1e-4 * float(scales.min()) if scales.size else a_max * 1e-6, a_max * 1e-6)
        k = max(1, math.ceil(PANELS_PER_DECADE * math.log10(a_max / a0)))
        self.edges = np.concatenate([[0.0], np.geomspace(a0, a_max, k + 1)])
        self.log = np.arange(k + 1) > 0                   # panel 0 linear in A, the others in ln A
        self.n = n

    def nodes(self, left, right, log, n=None):
        """(A, weight) of the rule over [left, right] (arrays broadcast; nodes on a new last axis),
        the weight holding dA (A d ln A on log panels)."""
        x, w = np.polynomial.legendre.leggauss(n or self.n)
        left, right, log = (np.asarray(a)[..., None] for a in (left, right, log))
        a = np.where(log, np.log(np.where(log, left, 1.0)), left)
        b = np.where(log, np.log(np.where(log, right, 1.0)), right)
        t = 0.5 * (a + b) + 0.5 * (b - a) * x
        A = np.where(log, np.exp(t), t)
        return A, 0.5 * (b - a) * w * np.where(log, A, 1.0)


def joint_limit(d, var0, g, *, level=0.95, at=(), a_max=A_MAX, nodes=GL_NODES):
    """The joint statement for one set of differences ``d`` (N,) or a batch (T, N), with
    var0 = σ_T² + σ_V² and g = s₁² (N,): a dict of arrays over the batch (scalars for one set):
    ``upper_limit`` (the posterior's ``level`` quantile), ``cdf`` (len(at), ...) the posterior CDF at
    the amplitudes ``at``, ``quadrature_error`` (bound on the CDF's error, module notes) and
    ``upper_limit_error`` (that bound over the posterior density at the limit)."""
    var0, g = np.asarray(var0, dtype=float), np.asarray(g, dtype=float)
    d = np.asarray(d, dtype=float)
    one = d.ndim == 1
    d = np.atleast_2d(d)                                               # (T, N)
    T = d.shape[0]
    pan = _Panels(var0, g, a_max, nodes)
    left, right = pan.edges[:-1], pan.edges[1:]
    sums = {}
    for n in (nodes, nodes // 2):
        A, w = pan.nodes(left, right, pan.log, n)                      # (P, n)
        ll = log_likelihood(A.reshape(-1), d, var0, g)                 # (T, P·n)
        sums[n] = (ll, w)
    ll, w = sums[nodes]
    lmax = ll.max(axis=1, keepdims=True)                               # the same shift for both rules
    parts = {n: np.sum((np.exp(s[0] - lmax) * s[1].reshape(-1)).reshape(T, -1, n), axis=2)
             for n, s in sums.items()}                                 # (T, P) per rule
    Z = parts[nodes].sum(axis=1)
    C = np.cumsum(parts[nodes], axis=1) / Z[:, None]
    C2 = np.cumsum(parts[nodes // 2], axis=1) / Z[:, None]
    qerr = np.max(np.abs(C - C2), axis=1)

    def partial(k, upto):
        """∫ from panel k's left edge to ``upto`` (T,) of the shifted likelihood, over Z."""
        A, wt = pan.nodes(left[k], upto, pan.log[k])
        return np.sum(np.exp(log_likelihood(A, d, var0, g) - lmax) * wt, axis=1) / Z

    before = np.concatenate([np.zeros((T, 1)), C[:, :-1]], axis=1)
    k = np.minimum(np.argmax(C >= level, axis=1), C.shape[1] - 1)     # the panel of the quantile
    need = level - before[np.arange(T), k]
    a, b = left[k].copy(), right[k].copy()
    lg = pan.log[k]
    for _ in range(60):                                                # bisection (in ln A on log panels)
        m = np.where(lg, np.sqrt(np.where(lg, a * b, 1.0)), 0.5 * (a + b))
        hi_side = partial(k, m) >= need
        b, a = np.where(hi_side, m, b), np.where(hi_side, a, m)
    ul = 0.5 * (a + b)
    dens = np.exp(log_likelihood(ul[:, None], d, var0, g)[:, 0] - lmax[:, 0]) / Z
    cdf = []
    for x in np.atleast_1d(np.asarray(at, dtype=float)):
        if x <= 0:
            cdf.append(np.zeros(T))
        elif x >= a_max:
            cdf.append(np.ones(T))
        else:
            kx = int(np.searchsorted(pan.edges, x, side="right") - 1)
            cdf.append(before[:, kx] + partial(np.full(T, kx), np.full(T, x)))
    out = {"upper_limit": ul, "cdf": np.array(cdf).reshape(-1, T), "quadrature_error": qerr,
           "upper_limit_error": qerr / dens}
    if one:
        out = {k_: (v[..., 0] if v.ndim else v) for k_, v in out.items()}
        out = {k_: (float(v) if np.ndim(v) == 0 else v) for k_, v in out.items()}
    return out


def joint_summary(rows, *, amplitude, interval, a_max=A_MAX, grid=None):
    """``vlbi.joint`` of the summary from the per-pulsar rows (GLS fit: the published one)."""
    d = np.array([r["px_timing"] - r["px_vlbi"] for r in rows])
    var0 = np.array([r["px_timing_err"] ** 2 + r["px_vlbi_err_used"] ** 2 for r in rows])
    g = np.array([r["px_gwb_spread_per_amplitude"] ** 2 for r in rows])
    amps = np.concatenate([[0.0], np.geomspace(1e-17, a_max, 151)]) if grid is None else np.asarray(grid)
    ll = log_likelihood(amps, d, var0, g)
    res = joint_limit(d, var0, g, at=(amplitude, *interval), a_max=a_max)
    l0 = float(log_likelihood([0.0], d, var0, g)[0])
    la = float(log_likelihood([amplitude], d, var0, g)[0])
    i = int(np.argmax(ll))
    return {"pulsars": [r["pulsar"] for r in rows], "amplitudes": amps.tolist(), "log_likelihood": ll.tolist(),
            "upper_limit_95": res["upper_limit"], "ng15_percentile": float(res["cdf"][0]),
            "cdf_interval": [float(res["cdf"][1]), float(res["cdf"][2])],
            "amplitude": float(amplitude), "interval": list(map(float, interval)),
            "log_likelihood_ratio": la - l0, "likelihood_ratio": math.exp(la - l0),
            "max_likelihood_amplitude_on_grid": float(amps[i]),
            "quadrature_error": res["quadrature_error"], "upper_limit_error": res["upper_limit_error"],
            "prior": f"uniform in A on [0, {a_max:g}]", "consistent": bool(res["cdf"][0] < 0.95)}


def expected_limits(rows, *, amplitude, draws=SENSITIVITY_DRAWS, seed=0, level=0.95, a_max=A_MAX,
                    return_limits=False):
    """``vlbi.sensitivity.joint`` from :func:`sensitivity_rows`'s rows: the joint ``level`` upper
    limit (:func:`joint_limit`, prior uniform in A on [0, ``a_max``]) that these errors allow, over
    ``draws`` sets of differences drawn as d = z √(σ_T² + σ_V² + A² s₁²), z =
    ``numpy.random.default_rng(seed).standard_normal((draws, N))`` (N pulsars, in the rows' order),
    once with A = 0 (``at_zero``: no background) and once at the report's amplitude
    (``at_amplitude``), the same z for both.

    Each has the ``median`` and the ``p16``/``p84`` quantiles of the limit over the draws (the
    range a single data set would give), ``median_mc_error`` the Monte-Carlo error of the median
    (half the distance between the quantiles 0.5 ∓ 1/(2√draws): the binomial 1σ of the number of
    draws below the median, distribution-free), and ``upper_limit_error_max`` the largest quadrature
    bound of a draw's limit.  With ``return_limits`` also {"at_zero", "at_amplitude": the draws'
    limits (draws,)}."""
    var0 = np.array([r["px_timing_err"] ** 2 + r["px_vlbi_err_used"] ** 2 for r in rows])
    g = np.array([r["px_gwb_spread_per_amplitude"] ** 2 for r in rows])
    z = np.random.default_rng(seed).standard_normal((draws, len(rows)))
    out = {"pulsars": [r["pulsar"] for r in rows], "draws": int(draws), "seed": int(seed), "level": float(level),
           "prior": f"uniform in A on [0, {a_max:g}]"}
    limits = {}
    for key, A in (("at_zero", 0.0), ("at_amplitude", float(amplitude))):
        res = joint_limit(z * np.sqrt(var0 + A**2 * g), var0, g, level=level, a_max=a_max)
        ul = res["upper_limit"]
        q = np.quantile(ul, [0.16, 0.5, 0.84, 0.5 - 0.5 / math.sqrt(draws), 0.5 + 0.5 / math.sqrt(draws)])
        out[key] = {"amplitude": A, "median": float(q[1]), "p16": float(q[0]), "p84": float(q[2]),
                    "median_mc_error": float(0.5 * (q[4] - q[3])),
                    "upper_limit_error_max": float(np.max(res["upper_limit_error"]))}
        limits[key] = ul
    return (out, limits) if return_limits else out


# --------------------------------------------------------------------------- report

def make_figure(out, rows, joint, *, amplitude, interval):
    """``vlbi_parallax.png/.pdf``: the per-pulsar differences against the predicted spread, and
    the joint profile likelihood."""
    import matplotlib  # lazy: matplotlib only when a report draws its figures (import cost)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as above

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11.5, 4.6), layout="constrained")
    s = np.array([r["px_gwb_spread"] for r in rows])
    xerr = np.array([[r["px_gwb_spread"] - r["px_gwb_spread_lo"] for r in rows],
                     [r["px_gwb_spread_hi"] - r["px_gwb_spread"] for r in rows]])
    dw = np.array([r["delta_without"] for r in rows])
    dg = np.array([r["delta_with"] for r in rows])
    a1.axhspan(-2, 2, color="0.92", zorder=0)
    for y in (-2, 2):
        a1.axhline(y, color="0.6", lw=0.8, ls="--")
    a1.axhline(0, color="0.6", lw=0.5)
    a1.vlines(s, dw, dg, color="0.5", lw=0.8)
    a1.plot(s, dw, "o", mfc="none", mec="C0", ms=7, label="without the background")
    a1.errorbar(s, dg, xerr=xerr, fmt="o", color="C3", ms=4, lw=0.8,
                label=f"with its spread at A = {amplitude:.2g} (bar: {interval[0]:.2g}–{interval[1]:.2g})")
    for r, x, y in zip(rows, s, dw):
        a1.annotate(r["pulsar"], (x, y), xytext=(4, 3), textcoords="offset points", fontsize=7)
    a1.set_xscale("log")
    a1.set_xlabel("predicted background spread of the timing parallax (GLS fit) [mas]")
    a1.set_ylabel("(π_timing − π_VLBI) / combined σ")
    a1.set_title("Per pulsar: timing − VLBI parallax", fontsize=10)
    a1.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)

    A = np.asarray(joint["amplitudes"])
    ll = np.asarray(joint["log_likelihood"])
    pos = A > 0
    l0 = ll[~pos][0] if (~pos).any() else ll[0]
    a2.plot(A[pos], ll[pos] - l0, color="k", lw=1.5, label="ln L(A) − ln L(0)")
    a2.axvspan(*interval, color="C0", alpha=0.2, label="NANOGrav 15-yr 90 %")
    a2.axvline(amplitude, color="C0", lw=1.2,
               label=f"A = {amplitude:.2g} (posterior CDF {100 * joint['ng15_percentile']:.2g} %)")
    a2.axvline(joint["upper_limit_95"], color="C3", ls="--", lw=1.2,
               label=f"95 % upper limit {joint['upper_limit_95']:.2g}")
    a2.axhline(0, color="0.7", lw=0.5)
    a2.set_xscale("log")
    a2.set_xlabel("background amplitude A")
    a2.set_ylabel("ln L(A) − ln L(0)")
    lo_y = max(float(np.min(ll[pos] - l0)), -30.0)
    a2.set_ylim(lo_y, max(1.0, float(np.max(ll[pos] - l0)) + 0.5))
    a2.set_title(f"Jointly, {len(rows)} pulsars (prior uniform in A)", fontsize=10)
    a2.legend(fontsize=7, loc="lower left")
    files = save_figure(fig, out, "vlbi_parallax")
    plt.close(fig)
    return files


def _g(x, fmt=".3g"):
    return "—" if x is None else format(x, fmt)


def readme_lines(rows, skipped, joint, *, source, amplitude):
    """The README section."""
    lines = ["", "## Timing against VLBI parallaxes (Ellis et al. 2012, Table 3, for the array)", "",
             f"VLBI parallaxes from `{source}`: {len(rows)} pulsar(s) of the release matched. Per pulsar: the "
             "published timing PX ± its uncertainty, the VLBI PX (+/− errors; the one on the timing side is used), "
             f"the background's spread s of the published (GLS) fit's PX at A = {amplitude:.2g}, the signed "
             "difference timing − VLBI over the combined error in quadrature without and with s, and the paper's "
             "own per-pulsar 95 % limit (P(Δ > 2) = 95 %, Δ = |π_V − π_fit| / (σ_V + σ_f), the truth the published "
             "value) for the WLS and the GLS fit. Parallaxes in mas.", "",
             "| pulsar | timing PX | VLBI PX | GWB spread | Δ without | Δ with | limit WLS | limit GLS |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['pulsar']} | {r['px_timing']:.3f} ± {r['px_timing_err']:.3f} | {r['px_vlbi']:.3f} "
                     f"+{r['px_vlbi_err_plus']:.3f}/−{r['px_vlbi_err_minus']:.3f} | {r['px_gwb_spread']:.2g} | "
                     f"{r['delta_without']:+.2f} | {r['delta_with']:+.2f} | {_g(r['limit_95_wls'], '.2g')} | "
                     f"{_g(r['limit_95_gls'], '.2g')} |")
    if any(r["limit_95_wls"] == 0.0 or r["limit_95_gls"] == 0.0 for r in rows):
        lines += ["", "A limit of 0: the rule is met at A = 0 already (the difference alone exceeds 2 summed errors)."]
    if skipped:
        lines += ["", "Skipped VLBI rows: " + "; ".join(f"{k} — {v}" for k, v in skipped.items()) + "."]
    if joint is not None:
        verdict = ("consistent with" if joint["consistent"] else "in tension with")
        ci = joint["cdf_interval"]
        ratio = max(r["px_gwb_spread"] / math.hypot(r["px_timing_err"], r["px_vlbi_err_used"]) for r in rows)
        lines += ["", f"**Jointly** (independent Gaussian differences, prior uniform in A on [0, {A_MAX:g}]): 95 % "
                  f"upper limit A < {joint['upper_limit_95']:.3g} (quadrature error on it "
                  f"{joint['upper_limit_error']:.1g}); A = {amplitude:.2g} lies at the "
                  f"{100 * joint['ng15_percentile']:.2g} % point of the posterior (its 90 % interval at "
                  f"{100 * ci[0]:.2g}–{100 * ci[1]:.2g} %), and L({amplitude:.2g}) / L(0) = "
                  f"{joint['likelihood_ratio']:.4f}: the parallaxes alone are {verdict} the measured background "
                  f"(at that amplitude the largest spread over a pulsar's combined error is {ratio:.2g})."]
        peak = max(joint["log_likelihood"]) - joint["log_likelihood"][0]
        if peak > 1.0:
            ml = joint["max_likelihood_amplitude_on_grid"]
            lines[-1] += (f" The likelihood peaks at A ≈ {ml:.2g} (ln L − ln L(0) = {peak:.2f} on the grid): "
                          "the differences scatter more than their errors allow, which "
                          "extra background spread absorbs as well as any other unmodelled error would; under the "
                          "uniform prior that puts the posterior's mass there, so a small percentile of the measured "
                          "amplitude comes from the prior and this excess, not from a tension.")
        lines += [
                  "", "![timing against VLBI parallaxes](vlbi_parallax.png)",
                  "", f"Table: `{VLBI_CSV}`."]
    return lines


def make_sensitivity_figure(out, rows, joint, limits, *, amplitude, interval):
    """``vlbi_sensitivity.png/.pdf``: per pulsar the background's spread s(A) against its combined
    error (they cross at A_eq), and the draws' joint upper limits at A = 0 and at the amplitude."""
    import matplotlib  # lazy: matplotlib only when a report draws its figures (import cost)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as above

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11.5, 4.6), layout="constrained")
    top = max([joint["at_zero"]["p84"], joint["at_amplitude"]["p84"]]
              + [r["amplitude_equal_spread"] for r in rows if r["amplitude_equal_spread"] is not None])
    A = np.geomspace(min(1e-16, 0.1 * interval[0]), min(A_MAX, 10.0 * top), 200)
    for i, r in enumerate(rows):
        c = f"C{i % 10}"
        comb = math.hypot(r["px_timing_err"], r["px_vlbi_err_used"])
        a1.plot(A, A * r["px_gwb_spread_per_amplitude"], color=c, lw=1.3, label=f"{r['pulsar']}: s(A)")
        a1.axhline(comb, color=c, ls="--", lw=1.0, label=f"{r['pulsar']}: √(σ_T² + σ_V²) = {comb:.3g} mas")
        if r["amplitude_equal_spread"] is not None:
            a1.plot(r["amplitude_equal_spread"], comb, "o", color=c, ms=5)
    a1.axvspan(*interval, color="0.6", alpha=0.3, label=f"NANOGrav 15-yr 90 % (A = {amplitude:.2g})")
    z = joint["at_zero"]
    a1.axvspan(z["p16"], z["p84"], color="C3", alpha=0.12)
    a1.axvline(z["median"], color="C3", ls=":", lw=1.2,
               label=f"expected joint 95 % limit, A = 0: median {z['median']:.2g} (16–84 % shaded)")
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_xlabel("background amplitude A")
    a1.set_ylabel("parallax [mas]")
    a1.set_title("Per pulsar: the background's PX spread (GLS fit) against the combined error "
                 "(dot: A_eq)", fontsize=9)
    a1.legend(fontsize=6.5, loc="upper left")
    lo = min(float(v.min()) for v in limits.values())
    hi = max(float(v.max()) for v in limits.values())
    bins = np.geomspace(lo / 1.05, hi * 1.05, 41)
    for key, c, lab in (("at_zero", "C0", "drawn with A = 0"), ("at_amplitude", "C3", f"drawn at A = {amplitude:.2g}")):
        a2.hist(limits[key], bins=bins, histtype="step", color=c, lw=1.3,
                label=f"{lab}: median {joint[key]['median']:.3g}")
        a2.axvline(joint[key]["median"], color=c, ls="--", lw=1.0)
    a2.axvline(amplitude, color="0.4", lw=1.0, label=f"A = {amplitude:.2g}")
    a2.set_xscale("log")
    a2.set_xlabel("joint 95 % upper limit on A")
    a2.set_ylabel("draws")
    a2.set_title(f"Expected joint limit, {len(rows)} pulsars, {joint['draws']} draws (prior uniform in A)",
                 fontsize=9)
    a2.legend(fontsize=7)
    files = save_figure(fig, out, "vlbi_sensitivity")
    plt.close(fig)
    return files


def sensitivity_readme_lines(rows, joint, *, source, amplitude, interval, skipped=None):
    """The README section of the pulsars without a timing value (``skipped`` listed when given)."""
    lo, hi = interval
    lines = ["", "## VLBI parallaxes: the astrometric sensitivity (no timing parallax values)", "",
             f"VLBI parallaxes from `{source}`: {len(rows)} pulsar(s) of the release fit PX but have no value for "
             "it. No timing − VLBI difference and no per-pulsar limit is given for them, because the release "
             "holds no timing parallax values (a Feather file holds the design matrix and the noise model, not "
             "the fitted values). What their errors allow: per pulsar the timing σ_T (the published error; for "
             "a Feather file the GLS formal error of its own model), the VLBI PX (+/− errors; the larger is used, "
             "the side being that of a timing value there is not), the background's spread s of the GLS fit's "
             f"PX at A = {amplitude:.2g} ({lo:.2g}–{hi:.2g}), s over the combined error √(σ_T² + σ_V²), and "
             "A_eq = √(σ_T² + σ_V²) / s₁, the amplitude where the spread equals the combined error. "
             "Parallaxes in mas.", "",
             f"| pulsar | timing σ_T | VLBI PX | GWB spread at {amplitude:.2g} | spread / error | A_eq |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['pulsar']} | {r['px_timing_err']:.3g} | {r['px_vlbi']:.3f} +{r['px_vlbi_err_plus']:.3f}/"
                     f"−{r['px_vlbi_err_minus']:.3f} | {r['px_gwb_spread']:.2g} ({r['px_gwb_spread_lo']:.2g}–"
                     f"{r['px_gwb_spread_hi']:.2g}) | {r['spread_over_error']:.2g} | "
                     f"{_g(r['amplitude_equal_spread'], '.3g')} |")
    if skipped:
        lines += ["", "Skipped VLBI rows: " + "; ".join(f"{k} — {v}" for k, v in skipped.items()) + "."]
    z, a = joint["at_zero"], joint["at_amplitude"]
    lines += ["", f"**Expected joint 95 % upper limit** (independent Gaussian differences drawn from these errors, "
              f"{joint['draws']} draws, seed {joint['seed']}, prior {joint['prior']}): with no background the "
              f"median limit is A < {z['median']:.3g} (16–84 % of the draws: {z['p16']:.3g}–{z['p84']:.3g}; "
              f"Monte-Carlo error on the median ±{z['median_mc_error']:.1g}); with the differences drawn at "
              f"A = {amplitude:.2g}, A < {a['median']:.3g} ({a['p16']:.3g}–{a['p84']:.3g}; "
              f"±{a['median_mc_error']:.1g}).",
              "", "![astrometric sensitivity to the background](vlbi_sensitivity.png)",
              "", f"Table: `{SENSITIVITY_CSV}`."]
    return lines


def vlbi_report(out, impacts, table, *, source, amplitude, interval, a_max=A_MAX, seed=0,
                draws=SENSITIVITY_DRAWS):
    """The report's VLBI part: returns (summary dict for ``summary.json['vlbi']``, README lines,
    figure file names); writes ``OUT/vlbi_parallaxes.csv`` and the figure, and for the pulsars
    without a timing value (:func:`sensitivity_rows`) ``OUT/vlbi_sensitivity.csv`` and its figure,
    with the expected limits of ``draws`` draws from ``seed`` (:func:`expected_limits`)."""
    rows, skipped = pulsar_rows(impacts, table, amplitude=amplitude, interval=interval, source=source)
    sens = sensitivity_rows(impacts, table, amplitude=amplitude, interval=interval)
    joint = joint_summary(rows, amplitude=amplitude, interval=interval, a_max=a_max) if rows else None
    write_csv(pathlib.Path(out) / VLBI_CSV, rows)
    files = make_figure(out, rows, joint, amplitude=amplitude, interval=interval) if rows else []
    keys = ("px_timing", "px_timing_err", "px_vlbi", "px_vlbi_err_plus", "px_vlbi_err_minus", "px_gwb_spread",
            "delta_without", "delta_with", "limit_95_wls", "limit_95_gls")
    lines = readme_lines(rows, skipped, joint, source=source, amplitude=amplitude) if rows or not sens else []
    sensitivity = None
    if sens:
        sjoint, limits = expected_limits(sens, amplitude=amplitude, draws=draws, seed=seed, a_max=a_max,
                                         return_limits=True)
        write_csv(pathlib.Path(out) / SENSITIVITY_CSV, sens)
        files += make_sensitivity_figure(out, sens, sjoint, limits, amplitude=amplitude, interval=interval)
        lines += sensitivity_readme_lines(sens, sjoint, source=source, amplitude=amplitude, interval=interval,
                                          skipped=None if rows else skipped)
        sensitivity = {"pulsars": {r["pulsar"]: {k: v for k, v in r.items() if k != "pulsar"} for r in sens},
                       "joint": sjoint}
    summary = {"source": str(source), "unit": "mas",
               "pulsars": {r["pulsar"]: {**{k: r[k] for k in keys},
                                         **{k: v for k, v in r.items() if k not in keys and k != "pulsar"}}
                           for r in rows},
               "skipped": skipped, "joint": joint, "sensitivity": sensitivity}
    return summary, lines, files
