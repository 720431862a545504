"""Checkpoints of a running sweep: finished tasks are stored as parts beside the output file
(:class:`PartStore`, keyed by a fingerprint of the configuration, seed and inputs) and merged by
:class:`TaskLedger`, so a killed run resumes with the tasks it had not finished.

Every part carries the SHA-256 of its arrays, the run's fingerprint and its task
(:func:`jaxtiming.io.output.save_checked_npz`): a part that is truncated, corrupted, foreign (from
a run with another configuration, seed or inputs) or misplaced is never trusted — it is
discarded with a warning naming the file, counted in ``PartStore.discarded`` and recomputed."""

from __future__ import annotations

import json
import pathlib
import shutil
import time
import warnings

from jaxtiming.errors import JaxtimingError
from jaxtiming.io.output import DamagedPartError, atomic_write_text, load_checked_npz, save_checked_npz

__all__ = ["PartStore", "TaskLedger"]


class PartStore:
    """Checkpoint directory of one sweep: ``config.json`` and one ``.npz`` per completed task.

    ``loaded`` counts the parts read back intact, ``discarded`` lists the file names of parts
    that were not (see the module notes)."""

    pattern = "a*_r*.npz"

    def __init__(self, directory, fingerprint: str):
        self.dir = pathlib.Path(directory)
        self.fingerprint = fingerprint
        self.loaded, self.discarded = 0, []
        cfg = self.dir / "config.json"
        if self.dir.exists() and cfg.exists():
            try:
                old = json.loads(cfg.read_text()).get("fingerprint")
            except (ValueError, AttributeError):
                old = None                  # a damaged config.json: its parts' own checks decide
                warnings.warn(f"{cfg}: unreadable; every part is checked against this run's fingerprint",
                              stacklevel=2)
            if old is not None and old != fingerprint:
                raise JaxtimingError(f"{self.dir}: checkpoint of a different sweep (configuration or inputs "
                                     f"changed); remove the directory or choose another output")
        else:
            self.dir.mkdir(parents=True, exist_ok=True)
            atomic_write_text(cfg, json.dumps({"fingerprint": fingerprint}))

    def _path(self, task):
        ia, r0, r1 = task
        return self.dir / f"a{ia:05d}_r{r0:07d}_{r1:07d}.npz"

    def has(self, task) -> bool:
        return self._path(task).exists()

    def load(self, task) -> dict:
        """The part of ``task``, verified; raises
        :class:`~jaxtiming.io.output.DamagedPartError` if it cannot be trusted."""
        return load_checked_npz(self._path(task), fingerprint=self.fingerprint, meta={"task": list(task)})[0]

    def get(self, task) -> dict | None:
        """The part of ``task`` if it is there and intact; None if it is absent, or damaged or
        foreign — then it is removed, named in a warning and listed in ``discarded``."""
        path = self._path(task)
        if not path.exists():
            return None
        try:
            part = self.load(task)
        except DamagedPartError as e:
            self.discarded.append(path.name)
            warnings.warn(f"{path}: checkpoint part discarded, {e.reason}; it is recomputed", stacklevel=2)
            path.unlink(missing_ok=True)
            return None
        self.loaded += 1
        return part

    def save(self, task, part: dict) -> None:
        save_checked_npz(self._path(task), part, fingerprint=self.fingerprint, meta={"task": list(task)},
                         note=lambda: f"{self.n_parts} completed checkpoint part(s) kept in {self.dir}: free "
                                      f"some space and run the same command again to resume from them")

    @property
    def n_parts(self) -> int:
        return len([p for p in self.dir.glob(self.pattern) if ".tmp" not in p.name])

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


class TaskLedger:
    """The tasks of a run and their checkpoints: intact tasks already in ``store`` (a PartStore)
    are loaded through ``put(task, part)`` at once, the rest (absent or discarded) are listed in
    ``todo``; ``finish`` puts a computed part, saves it and reports ``progress(done, total)``.
    ``setup_s`` and ``first_s`` (the first computed task, after the set-up) time the run from ``t0``."""

    def __init__(self, tasks, put, *, store=None, progress=None, t0=None):
        self._clock = time.perf_counter
        self.t0 = self._clock() if t0 is None else t0
        self.put, self.store, self.progress, self.total = put, store, progress, len(tasks)
        self.todo = []
        for t in tasks:
            part = store.get(t) if store is not None else None
            if part is not None:
                put(t, part)
            else:
                self.todo.append(t)
        self.setup_s = self._clock() - self.t0
        self.done = self.total - len(self.todo)
        self.first_s = None

    def finish(self, task, part) -> None:
        self.put(task, part)
        if self.store is not None:
            self.store.save(task, part)
        self.done += 1
        if self.first_s is None:
            self.first_s = self._clock() - self.t0 - self.setup_s
        if self.progress is not None:
            self.progress(self.done, self.total)
