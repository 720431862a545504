"""Faults in long runs (issue 20, item 4): damaged, truncated, tampered, foreign and misplaced
checkpoint parts are discarded, reported and recomputed, and the resumed file equals a clean run's
bit for bit; a second run on a locked output refuses, a stale lock is taken over; an output that
cannot be written fails before any compute; a full disk (a patched writer, and a real small
tmpfs where mounting is permitted) is one line that keeps the completed parts and leaves no
result or temporary file.  ``sweep``, the array sweep and ``paper`` follow the same rules.

The sweeps are the smallest ones of ``tests/test_array.py`` (one or two synthetic pulsars, 50
realisations, 100 sources, so the persistent XLA cache has their programs); two amplitudes give
two tasks, hence two checkpoint parts.
"""

import errno
import json
import os
import pathlib
import socket
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import jaxtiming  # noqa: F401
from jaxtiming.cli import main

xr = pytest.importorskip("xarray")

#: attributes that describe the run rather than its results (times, what was resumed)
RUN_ATTRS = {"timing", "resumed_tasks", "discarded_parts"}


def _sweep_args(pairs, out, seed=2):
    args = [x for par, tim in pairs for x in ("--par", str(par), "--tim", str(tim))]
    return ["sweep", *args, "--amplitudes", "1e-15,1e-14", "--realisations", "50", "--sources", "100",
            "--seed", str(seed), *(["--workers", "1"] if len(pairs) == 1 else []), "-o", str(out)]


def _write_pairs(d, n):
    from jaxtiming.io.par import write_par
    from jaxtiming.io.tim import write_tim
    from jaxtiming.simulate.synthetic import synthetic_array

    pairs = []
    for p in synthetic_array(n, span_yr=5.0, cadence_days=60.0):
        par, tim = d / f"{p.name}.par", d / f"{p.name}.tim"
        write_par(p.par, par)
        write_tim(p.tim, tim)
        pairs.append((par, tim))
    return pairs


def _clean_sweep(tmp_path_factory, name, n):
    """``n`` synthetic pulsars and the file of their clean (uninterrupted) sweep."""
    d = tmp_path_factory.mktemp(name)
    pairs = _write_pairs(d, n)
    clean = d / "clean.nc"
    assert main(_sweep_args(pairs, clean)) == 0
    return pairs, clean


@pytest.fixture(scope="module")
def one(tmp_path_factory):
    """One synthetic pulsar and the file of its clean sweep."""
    return _clean_sweep(tmp_path_factory, "one", 1)


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    """Two synthetic pulsars (array mode) and the file of their clean sweep."""
    return _clean_sweep(tmp_path_factory, "two", 2)


def _interrupted(monkeypatch, args, writer="jaxtiming.montecarlo.run.write_results"):
    """Run the sweep up to its final write and stop there (as a run killed after its last
    task): every checkpoint part is on disk, no results file."""
    class Stop(BaseException):
        pass

    def stop(*a, **k):
        raise Stop

    with monkeypatch.context() as m:
        m.setattr(writer, stop)
        with pytest.raises(Stop):
            main(args)


def _assert_same_file(a, b):
    """Every variable and coordinate bit for bit, and every attribute but the run's own."""
    da, db = xr.open_dataset(a), xr.open_dataset(b)
    assert set(da.variables) == set(db.variables)
    for k in da.variables:
        x, y = da[k].values, db[k].values
        assert x.dtype == y.dtype and x.shape == y.shape, k
        if x.dtype.kind == "O":
            assert x.tolist() == y.tolist(), k
        else:
            assert x.tobytes() == y.tobytes(), k
    assert {k: v for k, v in da.attrs.items() if k not in RUN_ATTRS} == \
        {k: v for k, v in db.attrs.items() if k not in RUN_ATTRS}
    return da, db


def _error_lines(err):
    return [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("warning: ")]


def _flip(path):
    raw = bytearray(path.read_bytes())
    mid = len(raw) // 2                     # inside the arrays' data (the headers are at the ends)
    for i in range(mid, mid + 8):
        raw[i] ^= 0xFF
    path.write_bytes(bytes(raw))


def _truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _tamper(path):
    """A valid zip whose arrays were changed after the checksum was taken (zip's CRC is fine)."""
    with np.load(path) as z:
        d = {k: z[k] for k in z.files}
    d["chi2"] = d["chi2"] * 1.0000001
    with open(path, "wb") as fh:
        np.savez(fh, **d)


def _empty(path):
    path.write_bytes(b"")


@pytest.mark.parametrize("damage, reason", [(_flip, "corrupted"), (_truncate, "truncated"),
                                            (_tamper, "checksum mismatch"), (_empty, "truncated")],
                         ids=["flipped-bytes", "truncated", "tampered", "empty"])
def test_damaged_part_is_recomputed_and_the_file_equals_a_clean_run(one, tmp_path, monkeypatch, capsys,
                                                                    damage, reason):
    pairs, clean = one
    out = tmp_path / "r.nc"
    args = _sweep_args(pairs, out)
    _interrupted(monkeypatch, args)
    parts = pathlib.Path(str(out) + ".parts")
    bad = sorted(parts.glob("a*.npz"))[1]
    assert len(list(parts.glob("a*.npz"))) == 2
    damage(bad)
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    warned = [ln for ln in err.splitlines() if "discarded" in ln]
    assert len(warned) == 1 and str(bad) in warned[0] and reason in warned[0], err
    _, b = _assert_same_file(clean, out)
    assert b.attrs["discarded_parts"] == 1 and b.attrs["resumed_tasks"] == 1
    assert not parts.exists()


@pytest.mark.parametrize("kind", ["foreign", "misplaced"])
def test_foreign_or_misplaced_part_is_discarded(one, tmp_path, monkeypatch, capsys, kind):
    """A part made with another seed (same file name, intact, valid checksum), or a part of this
    run under another task's name, is never trusted."""
    pairs, clean = one
    out = tmp_path / "r.nc"
    args = _sweep_args(pairs, out)
    _interrupted(monkeypatch, args)
    parts = pathlib.Path(str(out) + ".parts")
    target = sorted(parts.glob("a*.npz"))[0]
    if kind == "foreign":
        other = tmp_path / "other.nc"
        _interrupted(monkeypatch, _sweep_args(pairs, other, seed=3))
        source = pathlib.Path(str(other) + ".parts") / target.name
    else:
        source = sorted(parts.glob("a*.npz"))[1]
    target.write_bytes(source.read_bytes())
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert f"{target}: checkpoint part discarded, foreign" in err, err
    _, b = _assert_same_file(clean, out)
    assert b.attrs["discarded_parts"] == 1


def test_array_sweep_damaged_part_recomputed_equals_clean_run(two, tmp_path, monkeypatch, capsys):
    pairs, clean = two
    out = tmp_path / "a.nc"
    args = _sweep_args(pairs, out)
    _interrupted(monkeypatch, args, writer="jaxtiming.montecarlo.run.write_array_results")
    parts = pathlib.Path(str(out) + ".parts")
    bad = sorted(parts.glob("s*.npz"))[0]
    _flip(bad)
    capsys.readouterr()
    assert main(args) == 0
    assert f"{bad}: checkpoint part discarded" in capsys.readouterr().err
    _, b = _assert_same_file(clean, out)
    assert b.attrs["discarded_parts"] == 1 and b.attrs["resumed_tasks"] == 1


def _no_compute(monkeypatch):
    """Replace the sweep's set-up and compute with recorders: the test asserts they never ran."""
    calls = []
    from jaxtiming.cli import sweep as cli_sweep

    for mod, name in ((cli_sweep, "run_sweep"), (cli_sweep, "load_targets"), (cli_sweep, "load_target")):
        monkeypatch.setattr(mod, name, lambda *a, _n=name, **k: calls.append(_n))
    return calls


def test_second_run_on_a_locked_output_refuses(one, tmp_path, monkeypatch, capsys):
    """A live process (another interpreter) holds the output's lock: the sweep exits with status
    2 and one line naming that process, before any compute, and leaves the lock alone."""
    pairs, _ = one
    out = tmp_path / "r.nc"
    env = dict(os.environ, PYTHONPATH=str(pathlib.Path(jaxtiming.__file__).parents[1]), JAX_PLATFORMS="cpu")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom jaxtiming.io.output import output_lock\n"
         "with output_lock(sys.argv[1]):\n    print('held', flush=True)\n    time.sleep(120)\n", str(out)],
        stdout=subprocess.PIPE, env=env, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        calls = _no_compute(monkeypatch)
        assert main(_sweep_args(pairs, out)) == 2
        lines = _error_lines(capsys.readouterr().err)
        assert len(lines) == 1 and "another run is writing this output" in lines[0], lines
        assert f"pid {holder.pid} on {socket.gethostname()}" in lines[0] and str(out) + ".lock" in lines[0]
        assert calls == [] and pathlib.Path(str(out) + ".lock").exists()
    finally:
        holder.kill()
        holder.wait()


def test_lock_in_the_same_process_refuses_and_is_removed_after(tmp_path):
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.io.output import lock_path, output_lock

    out = tmp_path / "x.nc"
    with output_lock(out) as lock:
        assert lock == lock_path(out) and json.loads(lock.read_text())["pid"] == os.getpid()
        with pytest.raises(JaxtimingError, match="another run is writing this output"):
            with output_lock(out):
                pass
    assert not lock.exists()
    with output_lock(tmp_path) as lock:     # a directory's lock lies inside it
        assert lock == tmp_path / ".lock"
    assert not lock.exists()


def test_stale_lock_is_taken_over_and_reported(one, tmp_path, capsys):
    pairs, clean = one
    out = tmp_path / "r.nc"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()                             # its pid is no longer running
    lock = pathlib.Path(str(out) + ".lock")
    lock.write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(), "started": 0.0}))
    assert main(_sweep_args(pairs, out)) == 0
    err = capsys.readouterr().err
    assert f"{lock}: took over the stale lock" in err and f"pid {dead.pid}" in err, err
    assert not lock.exists()
    _assert_same_file(clean, out)


def _deny_write(monkeypatch, d):
    """Make ``d`` unwritable: chmod 0o500, and, for root (whom permissions do not stop), an
    ``os.access`` that says so too — the check the CLI makes."""
    os.chmod(d, 0o500)
    if os.geteuid() == 0:
        real = os.access

        def access(p, mode, *a, **k):
            if pathlib.Path(p).resolve() == d.resolve() and mode & os.W_OK:
                return False
            return real(p, mode, *a, **k)

        monkeypatch.setattr(os, "access", access)


@pytest.mark.parametrize("case", ["unwritable", "under-a-file", "parts-is-a-file"])
def test_unusable_output_fails_before_any_compute(one, tmp_path, monkeypatch, capsys, case):
    pairs, _ = one
    calls = _no_compute(monkeypatch)
    if case == "unwritable":
        d = tmp_path / "ro"
        d.mkdir()
        out, fragment = d / "r.nc", "is not writable"
        _deny_write(monkeypatch, d)
    elif case == "under-a-file":
        (tmp_path / "f").write_text("")
        out, fragment = tmp_path / "f" / "r.nc", "is a file, not a directory"
    else:
        out, fragment = tmp_path / "r.nc", "r.nc.parts: is a file, not a directory"
        pathlib.Path(str(out) + ".parts").write_text("")
    try:
        assert main(_sweep_args(pairs, out)) == 2
    finally:
        if case == "unwritable":
            os.chmod(out.parent, 0o700)
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and fragment in lines[0] and str(out) in lines[0], lines
    assert calls == []


def _enospc_after(n_ok, monkeypatch):
    """``np.savez`` that writes ``n_ok`` files, then writes half of the next and fails with ENOSPC."""
    real, count = np.savez, [0]

    def savez(file, *a, **k):
        count[0] += 1
        if count[0] <= n_ok:
            return real(file, *a, **k)
        file.write(b"PK\x03\x04 half a part")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savez", savez)


def test_disk_full_while_checkpointing_keeps_the_parts_and_resumes(one, tmp_path, monkeypatch, capsys):
    pairs, clean = one
    out = tmp_path / "r.nc"
    parts = pathlib.Path(str(out) + ".parts")
    with monkeypatch.context() as m:
        _enospc_after(1, m)
        assert main(_sweep_args(pairs, out)) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "no space left on device" in lines[0], lines
    assert f"1 completed checkpoint part(s) kept in {parts}" in lines[0]
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["a00000_r0000000_0000050.npz", "config.json"]
    assert not out.exists() and not list(tmp_path.rglob("*.tmp*"))
    assert main(_sweep_args(pairs, out)) == 0
    _, b = _assert_same_file(clean, out)
    assert b.attrs["resumed_tasks"] == 1


#: how a full disk reaches the results writer: plain, as h5py reports HDF5's write failure (an
#: OSError without errno), and wrapped in another exception
_H5_TEXT = ("Can't synchronously write data (file write failed: time = Thu Jan  1 00:00:00 2026, filename = 'r.nc', "
            "file descriptor = 3, errno = 28, error message = 'No space left on device', buf = 0x0)")


def _plain():
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _h5py():
    raise OSError(_H5_TEXT)


def _wrapped():
    try:
        raise OSError(errno.EDQUOT, os.strerror(errno.EDQUOT))
    except OSError as e:
        raise RuntimeError("Disable slist on flush dest failure failed") from e


def _fsync_fails_on(suffix, monkeypatch):
    """``os.fsync`` that fails with ENOSPC for a file whose name ends in ``suffix`` (after its
    data were written: as a full disk or quota shows on a network file system)."""
    real = os.fsync

    def fsync(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(suffix):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)


@pytest.mark.parametrize("fail", [_plain, _h5py, _wrapped, "disk-write"],
                         ids=["ENOSPC", "h5py-message", "EDQUOT-wrapped", "disk-write"])
def test_disk_full_in_the_results_writer_is_one_line(one, tmp_path, monkeypatch, capsys, fail):
    pairs, _ = one
    out = tmp_path / "r.nc"
    if fail == "disk-write":                # the results file's temporary copy is on disk, then fails
        if not os.path.exists("/proc/self/fd"):
            pytest.skip("needs /proc/self/fd")
        _fsync_fails_on("r.tmp.nc", monkeypatch)
    else:                                   # the NetCDF/HDF5 layer fails, as it reports it
        def to_netcdf(self, target, *a, **k):
            target.write(b"\x89HDF\r\n\x1a\n half a file")
            fail()

        monkeypatch.setattr(xr.Dataset, "to_netcdf", to_netcdf)
    assert main(_sweep_args(pairs, out)) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and lines[0].startswith(f"jaxtiming sweep: error: {out}: no space left on device"), lines
    parts = pathlib.Path(str(out) + ".parts")
    assert f"2 completed checkpoint part(s) kept in {parts}" in lines[0]
    assert len(list(parts.glob("a*.npz"))) == 2
    assert not out.exists() and not list(tmp_path.glob("*.tmp*")) and not list(tmp_path.glob("*.lock"))


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 1 MiB tmpfs (root only; skipped where mounting is not permitted)."""
    m = tmp_path / "mnt"
    m.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(m)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"mount -t tmpfs not permitted here: {r.stderr.strip()}")
    try:
        yield m
    finally:
        subprocess.run(["umount", str(m)], capture_output=True)


def test_real_full_disk_is_one_line_no_hdf5_crash(one, small_tmpfs, capsys):
    """On a tmpfs with room for the checkpoint parts but not for the results file: one line,
    both parts kept, no results or temporary file (HDF5 writing there directly segfaults)."""
    pairs, _ = one
    st = os.statvfs(small_tmpfs)
    # 48 KiB free: a lock file, config.json and two ~11 kB parts fit (4 KiB pages), the ~100 kB
    # results file does not
    (small_tmpfs / "filler").write_bytes(b"\0" * (st.f_bavail * st.f_frsize - 48 * 1024))
    out = small_tmpfs / "r.nc"
    assert main(_sweep_args(pairs, out)) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "no space left on device" in lines[0] and str(out) in lines[0], lines
    assert len(list(pathlib.Path(str(out) + ".parts").glob("a*.npz"))) == 2
    assert not out.exists() and not list(small_tmpfs.glob("*.tmp*")) and not list(small_tmpfs.glob("*.lock"))


# --------------------------------------------------------------------------------------- paper

def test_paper_unusable_directory_fails_before_any_compute(tmp_path, monkeypatch, capsys):
    import jaxtiming.paper.run as run

    calls = []
    monkeypatch.setattr(run, "_run_paper", lambda *a, **k: calls.append(1))
    (tmp_path / "f").write_text("")
    assert main(["paper", "--quick", "-o", str(tmp_path / "f" / "paper")]) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "cannot be created" in lines[0] and str(tmp_path / "f") in lines[0], lines
    d = tmp_path / "ro"
    d.mkdir()
    _deny_write(monkeypatch, d)
    try:
        assert main(["paper", "--quick", "-o", str(d)]) == 2
    finally:
        os.chmod(d, 0o700)
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "is not writable" in lines[0], lines
    assert calls == []


def test_paper_locked_directory_refuses(tmp_path, monkeypatch, capsys):
    import jaxtiming.paper.run as run
    from jaxtiming.io.output import output_lock

    calls = []
    monkeypatch.setattr(run, "_run_paper", lambda *a, **k: calls.append(1))
    with output_lock(tmp_path):
        assert main(["paper", "--quick", "-o", str(tmp_path)]) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and "another run is writing this output" in lines[0], lines
    assert calls == []


def test_paper_store_discards_a_damaged_sweep_and_stops_on_a_full_disk(tmp_path, monkeypatch, capsys):
    """The paper's stored sweeps: a damaged one is recomputed (with a warning), and a full disk
    while storing one is one line that keeps those already stored and leaves no temporary file."""
    import jaxtiming.paper.run as run

    def sweep(i):
        return {"offset": np.full((2, 3), float(i)), "parameters": ("F0", "F1"), "n": i}

    def fake_run(out, *a):
        store = run._Store(out / "runs")
        for i in range(3):
            res, cached = store.get(f"s{i}", [i], lambda i=i: sweep(i))
            assert res["parameters"] == ("F0", "F1") and res["n"] == i and (res["offset"] == i).all()
        return {}

    monkeypatch.setattr(run, "_run_paper", fake_run)
    with monkeypatch.context() as m:
        _enospc_after(2, m)
        assert main(["paper", "--quick", "-o", str(tmp_path)]) == 2
    lines = _error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and f"{tmp_path}" in lines[0] and "no space left on device" in lines[0], lines
    assert "sweeps already computed are kept" in lines[0]
    stored = sorted((tmp_path / "runs").glob("*.npz"))
    assert [p.name[:2] for p in stored] == ["s0", "s1"] and not list(tmp_path.rglob("*.tmp*"))
    _flip(stored[0])
    assert main(["paper", "--quick", "-o", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert f"{stored[0]}: stored sweep discarded" in err, err
    assert len(list((tmp_path / "runs").glob("*.npz"))) == 3 and not (tmp_path / ".lock").exists()


# ---------------------------------------------------------------------------------- the module

#: every STRIDE-th byte position is flipped and every STRIDE-th length tried (all of them: 13 s on
#: the 2-core development machine; a fifth keeps every kind of damage — zip directory, local
#: headers, .npy headers, data, the checksum entry — at a fifth of the time)
STRIDE = 5


def test_checked_npz_never_returns_damaged_data(tmp_path):
    """Single-byte corruptions and truncations of a checked part (one position in STRIDE) either
    read back the original arrays or raise DamagedPartError — never another exception, never
    other data."""
    from jaxtiming.io.output import DamagedPartError, load_checked_npz, save_checked_npz

    rng = np.random.default_rng(0)
    arrays = {"offset": rng.normal(size=(1, 3, 4)), "chi2": rng.normal(size=(1, 3))}
    p, q = tmp_path / "a.npz", tmp_path / "b.npz"
    save_checked_npz(p, arrays, fingerprint="f", meta={"task": [0, 0, 50]})
    raw = p.read_bytes()
    variants = [raw[:n] for n in range(0, len(raw), STRIDE)]
    variants += [raw[:i] + bytes([raw[i] ^ 0xFF]) + raw[i + 1:] for i in range(0, len(raw), STRIDE)]
    rejected = 0
    for v in variants:
        q.write_bytes(v)
        try:
            got, meta = load_checked_npz(q, fingerprint="f", meta={"task": [0, 0, 50]})
        except DamagedPartError:
            rejected += 1
            continue
        assert meta == {"task": [0, 0, 50]} and set(got) == set(arrays)
        for k in arrays:
            assert got[k].tobytes() == arrays[k].tobytes()
    assert rejected > len(variants) // 2    # every truncation and most flips (zip headers' spare bytes aside)
    with pytest.raises(DamagedPartError, match="foreign"):
        load_checked_npz(p, fingerprint="g")
    with pytest.raises(DamagedPartError, match="foreign"):
        load_checked_npz(p, fingerprint="f", meta={"task": [1, 0, 50]})
    np.savez(q, **arrays)                   # a valid .npz without the checksum entry
    with pytest.raises(DamagedPartError, match="no checksum"):
        load_checked_npz(q, fingerprint="f")
    with zipfile.ZipFile(q, "w") as z:      # not an .npz at all
        z.writestr("offset.npy", b"\x93NUMPY\x01\x00 damaged header")
    with pytest.raises(DamagedPartError, match="unreadable"):
        load_checked_npz(q, fingerprint="f")


def test_is_disk_full_follows_the_chain():
    from jaxtiming.io.output import is_disk_full

    for f in (_plain, _h5py, _wrapped):
        with pytest.raises(Exception) as e:
            f()
        assert is_disk_full(e.value)
    assert not is_disk_full(OSError(errno.EACCES, "Permission denied"))
    assert not is_disk_full(RuntimeError("Can't decrement id ref count"))


def test_errors_survive_a_worker_process():
    """The paper's second pulsar runs in a process of its own: its errors come back pickled."""
    import pickle

    from jaxtiming.io.output import DamagedPartError, DiskFullError

    for e in (DiskFullError("/x/r.nc", "2 parts kept"), DamagedPartError("/x/p.npz", "foreign")):
        f = pickle.loads(pickle.dumps(e))
        assert type(f) is type(e) and str(f) == str(e) and f.path == e.path


def test_check_output_paths(tmp_path):
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.io.output import check_output_dir, check_output_file

    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()          # checked, not created
    (tmp_path / "f").write_text("")
    with pytest.raises(JaxtimingError, match="is a file, not a directory"):
        check_output_dir(tmp_path / "f")
    with pytest.raises(JaxtimingError, match="is a directory; give a file name"):
        check_output_file(tmp_path, option="-o")
    with pytest.raises(JaxtimingError, match="must end in .nc"):
        check_output_file(tmp_path / "x.txt", (".nc",))
    assert check_output_file(tmp_path / "x.nc", (".nc",)) == str(tmp_path / "x.nc")
