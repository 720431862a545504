"""One registry of jaxtiming's in-memory caches, and :func:`clear_caches`.

Caches hold host-side work that repeats within a process (a pulsar's design matrix, Fourier
bases, compiled-program shapes, parsed clock files).  Each is a :class:`BoundedCache` — an
insertion-ordered dict that evicts its oldest entries past a count or byte limit — created with
a name and registered here, or a ``functools`` cache registered with :func:`register`.  Keys are
content fingerprints (:func:`fingerprint`), never ``id()``: an entry is found again only for
equal inputs.  :func:`clear_caches` empties every one (tests, long sessions, notebooks), and
:func:`cache_info` lists their sizes.  Host side only; nothing here is traced by JAX.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
from collections import OrderedDict

import numpy as np

__all__ = ["BoundedCache", "register", "clear_caches", "cache_info", "fingerprint", "cache_dir"]

_REGISTRY: dict = {}


class BoundedCache:
    """A dict-like cache of at most ``max_items`` entries and, with ``sizeof``, at most
    ``max_bytes`` bytes in all; the least recently stored entry goes first."""

    def __init__(self, name: str, *, max_items: int | None = None, max_bytes: int | None = None,
                 sizeof=None):
        self.name = name
        self.max_items, self.max_bytes, self.sizeof = max_items, max_bytes, sizeof
        self._d: OrderedDict = OrderedDict()
        register(name, self)

    def get(self, key, default=None):
        return self._d.get(key, default)

    def __contains__(self, key) -> bool:
        return key in self._d

    def __getitem__(self, key):
        return self._d[key]

    def __len__(self) -> int:
        return len(self._d)

    def pop(self, key, default=None):
        return self._d.pop(key, default)

    def put(self, key, value):
        """Store ``value`` under ``key`` (most recent), evicting the oldest entries past the limits."""
        self._d.pop(key, None)
        while self._d and self.max_items is not None and len(self._d) >= self.max_items:
            self._d.popitem(last=False)
        if self.max_bytes is not None and self.sizeof is not None:
            need = self.sizeof(value)
            while self._d and sum(self.sizeof(v) for v in self._d.values()) + need > self.max_bytes:
                self._d.popitem(last=False)
        self._d[key] = value
        return value

    __setitem__ = put

    def clear(self) -> None:
        self._d.clear()


def register(name: str, cache):
    """Register ``cache`` (anything with ``clear()`` or ``cache_clear()``) under ``name``; returns it."""
    if name in _REGISTRY and _REGISTRY[name] is not cache:
        raise ValueError(f"a cache named {name!r} is already registered")
    _REGISTRY[name] = cache
    return cache


def _size(cache) -> int:
    if hasattr(cache, "cache_info"):
        return cache.cache_info().currsize
    return len(cache)


def cache_info() -> dict:
    """{name: number of entries} of every registered cache."""
    return {name: _size(c) for name, c in sorted(_REGISTRY.items())}


def clear_caches() -> dict:
    """Empty every registered cache; returns {name: entries dropped}."""
    out = cache_info()
    for c in _REGISTRY.values():
        (c.cache_clear if hasattr(c, "cache_clear") else c.clear)()
    return out


def fingerprint(*parts) -> str:
    """A content hash of ``parts``: numpy/JAX arrays by dtype, shape and bytes; dicts by sorted
    items; other values by ``repr``.  Equal contents give equal fingerprints."""
    h = hashlib.blake2b(digest_size=16)

    def feed(x):
        if isinstance(x, dict):
            h.update(b"{")
            for k in sorted(x, key=str):
                feed(str(k))
                feed(x[k])
            h.update(b"}")
        elif isinstance(x, (list, tuple)):
            h.update(b"(")
            for v in x:
                feed(v)
            h.update(b")")
        elif hasattr(x, "shape") and hasattr(x, "dtype"):
            a = np.ascontiguousarray(np.asarray(x))
            if a.dtype == object:                       # strings, flag dicts: by value
                h.update(f"O{a.shape}".encode())
                feed(a.ravel().tolist())
                return
            h.update(f"{a.dtype}{a.shape}".encode())
            h.update(a.tobytes())
        else:
            h.update(repr(x).encode())

    for p in parts:
        feed(p)
    return h.hexdigest()


def cache_dir():
    """jaxtiming's cache directory: ``$JAXTIMING_CACHE``, else ``$XDG_CACHE_HOME/jaxtiming``,
    else ``~/.cache/jaxtiming`` (None when it cannot be created: nothing is cached then)."""
    d = os.environ.get("JAXTIMING_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "jaxtiming")
    try:
        pathlib.Path(d).mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return pathlib.Path(d)
