"""Checkpoints of a running sweep: finished tasks are stored as parts beside the output file
(:class:`PartStore`, keyed by a fingerprint of the configuration and inputs) and merged by
:class:`TaskLedger`, so a killed run resumes with the tasks it had not finished."""

from __future__ import annotations

import json
import os
import pathlib
import shutil

import numpy as np

from jaxtiming.errors import JaxtimingError

__all__ = ["PartStore", "TaskLedger"]


class PartStore:
    """Checkpoint directory of one sweep: ``config.json`` and one ``.npz`` per completed task."""

    def __init__(self, directory, fingerprint: str):
        self.dir = pathlib.Path(directory)
        self.fingerprint = fingerprint
        cfg = self.dir / "config.json"
        if self.dir.exists() and cfg.exists():
            old = json.loads(cfg.read_text()).get("fingerprint")
            if old != fingerprint:
                raise JaxtimingError(f"{self.dir}: checkpoint of a different sweep (configuration or inputs "
                                     f"changed); remove the directory or choose another output")
        else:
            self.dir.mkdir(parents=True, exist_ok=True)
            tmp = cfg.with_suffix(".tmp")
            tmp.write_text(json.dumps({"fingerprint": fingerprint}))
            os.replace(tmp, cfg)

    def _path(self, task):
        ia, r0, r1 = task
        return self.dir / f"a{ia:05d}_r{r0:07d}_{r1:07d}.npz"

    def has(self, task) -> bool:
        return self._path(task).exists()

    def load(self, task) -> dict:
        with np.load(self._path(task)) as z:
            return {k: z[k] for k in z.files}

    def save(self, task, part: dict) -> None:
        path = self._path(task)
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez(tmp, **part)
        os.replace(tmp, path)

    @property
    def n_parts(self) -> int:
        return len(list(self.dir.glob("a*_r*.npz")))

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


class TaskLedger:
    """The tasks of a run and their checkpoints: tasks already in ``store`` (a PartStore) are
    loaded through ``put(task, part)`` at once, the rest are listed in ``todo``; ``finish``
    puts a computed part, saves it and reports ``progress(done, total)``.  ``setup_s`` and
    ``first_s`` (the first computed task, after the set-up) time the run from ``t0``."""

    def __init__(self, tasks, put, *, store=None, progress=None, t0=None):
        import time

        self._clock = time.perf_counter
        self.t0 = self._clock() if t0 is None else t0
        self.put, self.store, self.progress, self.total = put, store, progress, len(tasks)
        self.todo = []
        for t in tasks:
            if store is not None and store.has(t):
                put(t, store.load(t))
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
