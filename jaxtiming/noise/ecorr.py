"""ECORR: a noise offset shared by the TOAs of one observing epoch of one backend.

Epochs follow PINT 1.1.8 (``pint.models.noise_model.get_ecorr_epochs``, the rule of enterprise's
``create_quantization_matrix``): for each ECORR selector, its TOAs are sorted by TDB time t [s];
a TOA joins the current epoch when t − t_first < ``dt`` (1 s, t_first the epoch's earliest TOA),
otherwise it opens a new epoch; epochs with fewer than ``nmin`` = 2 TOAs get no ECORR term.
Epochs are numbered selector by selector (par-file order), then in time order.
The covariance is C = U J Uᵀ with U (N, n_epoch) the 0/1 epoch matrix and J the ECORR² [s²]
of each epoch's selector; U is kept as one epoch index per TOA (−1: none).
"""

from __future__ import annotations

import numpy as np

from jaxtiming.errors import NoiseError

__all__ = ["ecorr_epochs", "ECORR_DT_S", "ECORR_NMIN"]

#: Largest separation [s] from an epoch's first TOA (PINT's and enterprise's ``dt=1``).
ECORR_DT_S = 1.0
#: Fewest TOAs an epoch needs to get an ECORR term (PINT's ``nmin=2``).
ECORR_NMIN = 2


def ecorr_epochs(t_s, masks, *, dt: float = ECORR_DT_S, nmin: int = ECORR_NMIN, names=None):
    """Group TOAs into ECORR epochs.

    Parameters
    ----------
    t_s : (N,) TDB times [s] (any origin).
    masks : sequence of (N,) bool, the TOAs of each ECORR selector.
    names : labels of the selectors for the error message (a TOA in two selectors).

    Returns
    -------
    epoch : (N,) int, the epoch of each TOA, −1 for none.
    owner : (n_epoch,) int, the selector of each epoch.
    """
    t = np.asarray(t_s, dtype=np.float64)
    epoch = np.full(len(t), -1, dtype=np.int64)
    seen = np.full(len(t), -1, dtype=np.int64)
    owner = []
    for j, m in enumerate(masks):
        idx = np.flatnonzero(m)
        both = idx[seen[idx] >= 0]
        if len(both):
            lab = names or [str(k) for k in range(len(masks))]
            raise NoiseError(f"ECORR {lab[j]} and {lab[seen[both[0]]]} both select TOA {both[0]} "
                             f"(and {len(both) - 1} more): one ECORR per TOA")
        seen[idx] = j
        if not len(idx):
            continue
        idx = idx[np.argsort(t[idx], kind="stable")]
        start = 0
        for i in range(1, len(idx) + 1):
            if i == len(idx) or t[idx[i]] - t[idx[start]] >= dt:
                if i - start >= nmin:
                    epoch[idx[start:i]] = len(owner)
                    owner.append(j)
                start = i
    return epoch, np.asarray(owner, dtype=np.int64)
