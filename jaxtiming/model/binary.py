"""Binary models: which one a par file selects, the keys it needs, and one dispatcher.

Models (``BINARY`` of the par file → the delay function):

========  ==============================================  ======  ===========================
BINARY    model                                           epoch   module
========  ==============================================  ======  ===========================
DD        Damour & Deruelle (1986), M2/SINI                T0      :mod:`.binary_dd`
DDK       DD + Kopeikin (1995, 1996) terms, DT92 KIN/KOM   T0      :mod:`.binary_ddk`
DDH       DD with H3/STIG (Freire & Wex 2010)              T0      :mod:`.binary_ddh`
BT        Blandford & Teukolsky (1976)                     T0      :mod:`.binary_bt`
ELL1      Lange et al. (2001), M2/SINI                     TASC    :mod:`.binary_ell1`
ELL1H     ELL1 with H3/H4/STIG (Freire & Wex 2010)         TASC    :mod:`.binary_ell1h`
T2        Tempo2's general model, resolved as below        T0/TASC
========  ==============================================  ======  ===========================

``BINARY T2`` (Tempo2) is resolved from the keys present, as Tempo2's T2 model chooses its
form: EPS1, EPS2 or TASC → the ELL1 form (TASC required); else KIN → DDK with Tempo2's IAU
KIN/KOM (model name ``"T2"``, see :mod:`.binary_ddk`); else DD.  T2 with H3 is refused:
Tempo2's T2 treats the orthometric parameters with its own (FW10 eq. 28) form, which is not
implemented here; use ``BINARY ELL1H`` or ``DDH`` for PINT's forms.

Transforms: :func:`binary_delay` is pure (jit with ``model``/``nharms`` static, vmap, jacfwd).
"""

from __future__ import annotations

from jaxtiming.errors import ModelError
from jaxtiming.model.binary_bt import bt_delay
from jaxtiming.model.binary_ddh import ddh_delay
from jaxtiming.model.binary_ddk import binary_delay as dd_binary_delay
from jaxtiming.model.binary_ell1 import ell1_delay
from jaxtiming.model.binary_ell1h import ell1h_delay

__all__ = ["BINARY_MODELS", "SUPPORTED_BINARIES", "resolve_binary", "binary_epoch_key",
           "missing_binary_keys", "check_binary", "binary_delay"]

#: BINARY values of a par file that the model accepts.
SUPPORTED_BINARIES = ("DD", "DDK", "DDH", "BT", "ELL1", "ELL1H", "T2")
#: Model names accepted by :func:`binary_delay` (``"T2"``: DDK with Tempo2's KIN/KOM).
BINARY_MODELS = ("DD", "DDK", "DDH", "BT", "ELL1", "ELL1H", "T2")
_ELL1_FORM = ("ELL1", "ELL1H")


def resolve_binary(binary: str, keys) -> str:
    """The model that evaluates a par file's ``BINARY`` given its parameter names ``keys``.

    Raises
    ------
    ModelError
        BINARY not supported, or T2 with H3.
    """
    b = binary.upper()
    if b not in SUPPORTED_BINARIES:
        raise ModelError(f"BINARY {b} is not supported (supported: {', '.join(SUPPORTED_BINARIES)})")
    if b != "T2":
        return b
    keys = set(keys)
    if "H3" in keys:
        raise ModelError("BINARY T2 with H3 is not supported (Tempo2's T2 orthometric form); "
                         "use BINARY ELL1H or DDH")
    if keys & {"EPS1", "EPS2", "TASC"}:
        return "ELL1"
    return "T2" if "KIN" in keys else "DD"


def binary_epoch_key(model: str) -> str:
    """Reference epoch of a (resolved) model: ``"TASC"`` for the ELL1 forms, else ``"T0"``."""
    return "TASC" if model in _ELL1_FORM else "T0"


def missing_binary_keys(model: str, keys) -> list:
    """Parameters a resolved ``model`` needs that are absent from ``keys`` (in a fixed order).

    Every model needs A1, PB or FB0, and its epoch (T0 or TASC); DDK and T2 need KIN; DDH
    needs H3 and STIG; ELL1H needs H3.
    """
    keys = set(keys)
    need = ["A1"]
    if "FB0" not in keys:
        need.append("PB")
    need.append(binary_epoch_key(model))
    need += {"DDK": ["KIN"], "T2": ["KIN"], "DDH": ["H3", "STIG"], "ELL1H": ["H3"]}.get(model, [])
    return [k for k in need if k not in keys]


def check_binary(binary, keys, *, source=None) -> str | None:
    """Resolve ``binary`` (None: no binary) and check its keys; return the resolved model.

    Raises
    ------
    ModelError
        One line naming ``source`` (the par file) and the unsupported BINARY, the missing key,
        or the conflicting keys (ELL1H with both H4 and STIG).
    """
    if binary is None:
        return None
    where = f"{source}: " if source else ""
    try:
        model = resolve_binary(binary, keys)
    except ModelError as err:
        raise ModelError(f"{where}{err}") from None
    missing = missing_binary_keys(model, keys)
    if missing:
        alt = " (or FB0)" if missing[0] == "PB" else ""
        raise ModelError(f"{where}BINARY {binary.upper()} needs {missing[0]}{alt}, which is missing")
    if model == "ELL1H" and {"H4", "STIG"} <= set(keys):
        raise ModelError(f"{where}BINARY ELL1H can use H4 or STIG, not both")
    return model


def binary_delay(tt_s, params, geom=None, *, model: str, nharms=None):
    """Binary delay [s] of a resolved ``model`` (the amount subtracted from the barycentric time).

    Parameters
    ----------
    tt_s : (N,) array
        (barycentric time − the delays applied before the binary) − the model's epoch
        (:func:`binary_epoch_key`: TASC for ELL1/ELL1H, T0 otherwise) [s].
    params : dict
        Par-file names and units (see each model's module).
    geom : dict, optional
        Sky geometry for DDK/T2 (see :func:`jaxtiming.model.binary_ddk.binary_delay`).
    model : str, static
        One of :data:`BINARY_MODELS`.
    nharms : int, optional, static
        NHARMS (ELL1H with H4).

    Transforms: jit (``model``, ``nharms`` static), vmap, jacfwd safe.
    """
    if model in ("DD", "DDK", "T2"):
        return dd_binary_delay(tt_s, params, geom, model=model)
    if model == "DDH":
        return ddh_delay(tt_s, params)
    if model == "BT":
        return bt_delay(tt_s, params)
    if model == "ELL1":
        return ell1_delay(tt_s, params)
    if model == "ELL1H":
        return ell1h_delay(tt_s, params, nharms=nharms)
    raise ModelError(f"unknown binary model {model!r}; expected one of {BINARY_MODELS}")
