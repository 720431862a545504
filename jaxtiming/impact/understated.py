"""Which published uncertainties the background makes too small: the rule behind the impact
report's *understated* headline, its two README tables and ``summary.json``'s ``understated``.

Per row of :func:`jaxtiming.impact.report.parameter_rows` (one pulsar, one listed parameter):

* ``formal_over_published`` = formal_error / published_error — our GLS formal error (the par
  file's timing model fitted with the release's noise model) over the par file's uncertainty;
* ``understated`` = the GLS fit's true spread (noise + background) / published_error
  = ``formal_over_published`` × ``ratio_gls``.

A row is **understated by the background** when ``understated`` > :data:`UNDERSTATED` and
|``formal_over_published`` − 1| ≤ :data:`FORMAL_TOLERANCE`: our fit reproduces the published
uncertainty to 20 %, so the inflation comes from the background (``ratio_gls`` > 1.5 / 1.2 = 1.25).
Only these rows are counted in the headline.

A row with |``formal_over_published`` − 1| > :data:`FORMAL_TOLERANCE` is listed apart, in the
table *formal error differs from the published one*, with its factor, whatever its
``understated``: there the ratio to the published σ mixes the background with a difference of
noise model or fit, and the report does not attribute it to the background.  A row without a
finite factor (no published uncertainty, or no finite positive formal error) is in neither list.

For a Feather release the published uncertainty is the GLS formal error itself
(:mod:`jaxtiming.impact.feather`): every factor is 1 and every row over ×1.5 is counted.

Host-side Python.
"""

from __future__ import annotations

import math

__all__ = ["UNDERSTATED", "FORMAL_TOLERANCE", "formal_over_published", "understated_by_background",
           "formal_differs", "understated_summary", "understated_lines"]

#: a published uncertainty is listed as understated above this factor (the issue's ×1.5)
UNDERSTATED = 1.5
#: |formal/published − 1| above which our GLS formal error is said to differ from the published one
FORMAL_TOLERANCE = 0.2


def formal_over_published(row) -> float | None:
    """formal_error / published_error of a row, ``None`` unless both are finite and > 0."""
    f, p = row.get("formal_error"), row.get("published_error")
    if f is None or p is None or not (math.isfinite(f) and math.isfinite(p) and f > 0 and p > 0):
        return None
    return f / p


def formal_differs(row) -> bool:
    """|formal/published − 1| > :data:`FORMAL_TOLERANCE` (module notes)."""
    k = formal_over_published(row)
    return k is not None and abs(k - 1.0) > FORMAL_TOLERANCE


def understated_by_background(row) -> bool:
    """``understated`` > :data:`UNDERSTATED` with |formal/published − 1| ≤ :data:`FORMAL_TOLERANCE`."""
    k, u = formal_over_published(row), row.get("understated")
    return k is not None and u is not None and u > UNDERSTATED and abs(k - 1.0) <= FORMAL_TOLERANCE


def _by_background(rows):
    return sorted((r for r in rows if understated_by_background(r)), key=lambda r: -r["understated"])


def _differing(rows):
    return sorted((r for r in rows if formal_differs(r)), key=lambda r: -abs(math.log(formal_over_published(r))))


def understated_summary(rows) -> dict:
    """``summary.json``'s ``understated``: the rule's thresholds, the rows counted in the headline
    (largest understated first) and those whose formal error differs (largest |log factor| first)."""
    bg, diff = _by_background(rows), _differing(rows)
    return {
        "threshold": UNDERSTATED, "formal_tolerance": FORMAL_TOLERANCE,
        "rule": (f"understated by the background: understated > {UNDERSTATED:g} and |formal_error/published_error - 1| "
                 f"<= {FORMAL_TOLERANCE:g}; rows with |formal_error/published_error - 1| > {FORMAL_TOLERANCE:g} "
                 "are listed apart (formal_differs) and not counted"),
        "rows": len(rows),
        "n_by_background": len(bg),
        "by_background": [{"pulsar": r["pulsar"], "parameter": r["parameter"], "understated": r["understated"],
                           "ratio_gls": r["ratio_gls"], "formal_over_published": formal_over_published(r)}
                          for r in bg],
        "n_formal_differs": len(diff),
        "n_formal_differs_over_threshold": sum(1 for r in diff if (r["understated"] or 0) > UNDERSTATED),
        "formal_differs": [{"pulsar": r["pulsar"], "parameter": r["parameter"],
                            "formal_over_published": formal_over_published(r), "understated": r["understated"],
                            "ratio_gls": r["ratio_gls"]} for r in diff],
    }


def _g(x, fmt):
    return "–" if x is None else format(x, fmt)


def understated_lines(rows) -> list:
    """The README's two sections (Markdown lines): the published uncertainties the background
    understates by more than ×1.5, and the rows whose formal error differs from the published one."""
    bg, diff = _by_background(rows), _differing(rows)
    lines = ["", f"## Published uncertainties the background understates by more than ×{UNDERSTATED:g}", "",
             f"*understated* = (GLS formal σ × ratio GLS) / published σ. A row is counted here when understated > "
             f"{UNDERSTATED:g} and our GLS formal σ is within {100 * FORMAL_TOLERANCE:.0f} % of the published σ "
             f"(|formal/published − 1| ≤ {FORMAL_TOLERANCE:g}), so that the inflation is the background's; rows whose "
             "formal σ differs more are in the next table, not here.", ""]
    if bg:
        lines += ["| pulsar | parameter | published σ | GLS formal σ | formal/published | GWB spread | understated | "
                  "P(GWB > 1σ) | ratio WLS | ratio GLS |", "|---|---|---|---|---|---|---|---|---|---|"]
        for r in bg:
            lines.append(f"| {r['pulsar']} | {r['parameter']} | {r['published_error']:.3g} | {r['formal_error']:.3g} | "
                         f"{formal_over_published(r):.2f} | {_g(r['gwb_std'], '.3g')} | {r['understated']:.2f} | "
                         f"{(r['p_exceed_1sigma'] or 0):.2f} | {_g(r['ratio_wls'], '.2f')} | "
                         f"{_g(r['ratio_gls'], '.2f')} |")
    else:
        lines.append("None.")
    lines += ["", f"## Formal error differs from the published one (by more than {100 * FORMAL_TOLERANCE:.0f} %)", "",
              f"Rows with |formal/published − 1| > {FORMAL_TOLERANCE:g}: our GLS fit with the release's noise model "
              "does not reproduce the par file's uncertainty (a difference of noise model or fit), so their "
              "*understated* is not attributed to the background and they are not counted above. Largest "
              "difference first.", ""]
    if diff:
        lines += ["| pulsar | parameter | published σ | GLS formal σ | formal/published | understated | ratio GLS |",
                  "|---|---|---|---|---|---|---|"]
        for r in diff:
            lines.append(f"| {r['pulsar']} | {r['parameter']} | {r['published_error']:.3g} | {r['formal_error']:.3g} | "
                         f"{formal_over_published(r):.2f} | {_g(r['understated'], '.2f')} | "
                         f"{_g(r['ratio_gls'], '.2f')} |")
    else:
        lines.append("None.")
    return lines
