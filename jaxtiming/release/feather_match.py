"""The match of design-matrix columns against candidate spans, and the choice of labels, shared by
:mod:`jaxtiming.release.feather_columns` and :mod:`jaxtiming.release.feather_binary`.

q = ‖m − Q Qᵀ m‖ / ‖m‖ (Q an orthonormal basis of the candidate's span, m the column): the sine
of the angle between the column and the span.  A column gets the label of the smallest span (then
the smallest q) with q below its kind's threshold, else none; a label is given once (the column
with the smaller q keeps it).

Host-side numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["span_residuals", "select"]


def span_residuals(Mn, B):
    """q of every column of Mn (N, m; unit columns) against the span of B (N, k)."""
    Q, _ = np.linalg.qr(B / np.linalg.norm(B, axis=0))
    R = Mn - Q @ (Q.T @ Mn)
    return np.linalg.norm(R, axis=0)


def select(opts, thresholds) -> dict:
    """{column: (pick, ok, next q)} from {column: [(dim, q, name, kind), …]} (module notes):
    ``pick`` the chosen (dim, q, name, kind), ``ok`` whether it names the column, ``next q`` the
    best q of another name; ``thresholds`` {kind: largest q}."""
    best = {}
    for b, o in opts.items():
        ok = sorted(x for x in o if x[1] <= thresholds[x[3]])
        by_q = sorted(o, key=lambda x: x[1])
        pick = ok[0] if ok else by_q[0]
        nxt = next((x[1] for x in by_q if x[2] != pick[2]), np.inf)
        best[b] = (pick, bool(ok), float(nxt))
    owner = {}
    for b, (pick, ok, _) in best.items():
        if ok and (pick[2] not in owner or pick[1] < best[owner[pick[2]]][0][1]):
            owner[pick[2]] = b
    return {b: (pick, ok and owner.get(pick[2]) == b, nxt) for b, (pick, ok, nxt) in best.items()}
