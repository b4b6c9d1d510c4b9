"""Running sweep members: in this process, in a local process pool, or on a Dask cluster.

Every executor maps one function, `run_member(toml, path, source, threads)`: "run this
resolved scenario (TOML text) to this file", returning a small JSON-able dict (status,
error, timings, the pid and host that ran it). The physics is deterministic for any thread
count, so every executor writes identical files.

Local pools use the "spawn" start method (numba's threading layer and fork do not mix) and
give each worker `cores // jobs` numba threads. A stop request (Ctrl-C, SIGTERM) is passed
to running members, which end cleanly after their current chunk of steps with a flushed,
"interrupted" file; members not started yet are cancelled.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from sphcli.cost.estimate import available_cores
from sphcli.errors import InputError, OutputError


@dataclass(frozen=True)
class Task:
    run_id: str
    toml: str
    path: str      # absolute output path
    source: str    # for messages
    checkpoint_every: int = 0  # save the member's state every this many steps (0: on a stop)


def default_threads(jobs: int, cores: int | None = None) -> int:
    """Numba threads per member so that jobs x threads <= cores."""
    cores = cores or available_cores()
    return max(1, cores // max(1, jobs))


def _one_line(exc: BaseException) -> str:
    from sphcli.errors import SphcliError

    text = str(exc).strip()
    if isinstance(exc, SphcliError):
        lines = text.splitlines()
        return "; ".join(lines) if lines else type(exc).__name__
    first = text.splitlines()[0] if text else ""
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def run_member(toml: str, path: str, source: str = "<sweep member>", threads: int | None = None,
               should_stop: Callable[[], bool] | None = None, checkpoint_every: int = 0) -> dict:
    """Run one resolved scenario to `path`. A previous attempt's file of this scenario
    that holds a valid checkpoint (a stopped member, or a killed one with
    `checkpoint_every`) is continued from it, exactly as `sphcli resume`; any other partial
    file is overwritten. Never raises for a failing member: the outcome is in the returned dict.
    Raises OutputInUse (exit 2, before anything is computed) when another process holds
    the member file's claim (another sweep of the folder, or `sphcli run -o` of it): the
    member is not failed, someone else is writing it."""
    from sphcli.io.h5md import OutputInUse

    t0 = time.perf_counter()
    out = {"status": "failed", "error": "", "wall_time_s": 0.0, "particle_steps_per_s": 0.0,
           "steps_done": 0, "frames": 0, "n_particles": 0, "pid": os.getpid(),
           "host": socket.gethostname(), "threads": threads}
    try:
        from sphcli.models import validate_document
        from sphcli.run.runner import partial_name, resume_file, resume_point, run_to_file
        from sphcli.scenario.reading import parse_toml_text

        loaded = validate_document(parse_toml_text(toml, source), source)
        stop = should_stop or _STOP_CHECK or (lambda: False)
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        # the newest attempt first: a --force run over a finished file writes NAME.h5.partial
        earlier = [p for p in (partial_name(Path(path)), Path(path))
                   if resume_point(p, toml) is not None]
        if earlier:
            result = resume_file(earlier[0], threads=threads, should_stop=stop)
            out["resumed_from_step"] = result.extra["resumed_from_step"]
        else:
            result = run_to_file(loaded, path, threads=threads, force=True, should_stop=stop,
                                 checkpoint_every=checkpoint_every)
        out.update(status=result.status, wall_time_s=round(result.wall_time, 4),
                   particle_steps_per_s=round(result.particle_steps_per_s, 1),
                   steps_done=result.steps_done, frames=result.frames,
                   n_particles=result.n_particles)
        from sphcli.run.driver import set_threads

        out["threads"] = set_threads(None)
        if result.status == "diverged":
            out["error"] = result.divergence.message.splitlines()[0]
        elif result.status == "interrupted":
            out["error"] = f"interrupted at step {result.steps_done}"
    except OutputInUse:
        raise
    except Exception as exc:  # a failing member must not stop the sweep
        out.update(status="failed", error=_one_line(exc),
                   wall_time_s=round(time.perf_counter() - t0, 4))
    return out


# --- in-process ---------------------------------------------------------------------------

_STOP_CHECK: Callable[[], bool] | None = None


def run_serial(tasks: list[Task], threads: int | None, on_result: Callable[[Task, dict], None],
               should_stop: Callable[[], bool]) -> None:
    for t in tasks:
        if should_stop():
            break
        on_result(t, run_member(t.toml, t.path, t.source, threads, should_stop,
                                t.checkpoint_every))


# --- local process pool -------------------------------------------------------------------

def _init_pool_worker(stop_event, parent_pid: int) -> None:
    """Runs in each spawned worker: members stop when the sweep asks; the worker leaves if
    the sweep process dies (so no orphan keeps writing a member file)."""
    import signal

    global _STOP_CHECK
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep process coordinates stops
    _STOP_CHECK = stop_event.is_set

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def run_pool(tasks: list[Task], jobs: int, threads: int | None,
             on_result: Callable[[Task, dict], None], should_stop: Callable[[], bool]) -> None:
    import multiprocessing as mp

    from sphcli.io.h5md import OutputInUse

    ctx = mp.get_context("spawn")
    stop_event = ctx.Event()
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init_pool_worker,
                             initargs=(stop_event, os.getpid())) as pool:
        pending = {pool.submit(run_member, t.toml, t.path, t.source, threads, None,
                               t.checkpoint_every): t for t in tasks}
        stopping = False
        while pending:
            if should_stop() and not stopping:
                stopping = True
                stop_event.set()
                for f in list(pending):
                    if f.cancel():
                        pending.pop(f)
            done, _ = wait(list(pending), timeout=0.2, return_when=FIRST_COMPLETED)
            for f in done:
                t = pending.pop(f)
                try:
                    res = f.result()
                except OutputInUse:  # another process writes this member: stop, exit 2
                    stop_event.set()
                    for g in pending:
                        g.cancel()
                    raise
                except Exception as exc:  # the worker process died
                    res = {"status": "failed", "error": f"worker process died ({_one_line(exc)})",
                           "pid": None, "host": socket.gethostname()}
                on_result(t, res)


# --- Dask ---------------------------------------------------------------------------------

def _host(address: str) -> str:
    from urllib.parse import urlparse

    return urlparse(address).hostname or address


def _dask_member(toml: str, path: str, source: str, threads: int | None, stop_name: str,
                 slots_by_host: dict | None = None, checkpoint_every: int = 0) -> dict:
    """run_member on a Dask worker. threads None = this host's cores // the task slots of
    all workers on this host (several worker processes may share a node). Checks the sweep's
    stop Event at most once a second."""
    if threads is None:
        try:
            from distributed import get_worker

            w = get_worker()
            slots = (slots_by_host or {}).get(_host(w.address)) or w.state.nthreads
        except Exception:
            slots = 1
        threads = default_threads(slots)
    last = [0.0, False]

    def should_stop() -> bool:
        now = time.monotonic()
        if not last[1] and now - last[0] > 1.0:
            last[0] = now
            try:
                from distributed import Event

                last[1] = Event(stop_name).is_set()
            except Exception:
                pass
        return last[1]

    return run_member(toml, path, source, threads, should_stop, checkpoint_every)


def run_dask(tasks: list[Task], address: str, jobs: int, threads: int | None,
             on_result: Callable[[Task, dict], None], should_stop: Callable[[], bool],
             note: Callable[[str], None] = lambda s: None) -> None:
    """`address` "local": a LocalCluster of `jobs` single-threaded worker processes; else a
    scheduler address (tcp://host:8786) of an existing cluster, whose workers must see the
    sweep folder at the same path (a shared file system)."""
    try:
        import distributed
    except ImportError:
        raise InputError("--dask needs the 'distributed' package "
                         "(pip install 'sphcli[dask]')") from None
    import uuid

    from sphcli.io.h5md import OutputInUse

    cluster = None
    try:
        if address == "local":
            try:
                cluster = distributed.LocalCluster(n_workers=jobs, threads_per_worker=1,
                                                   processes=True, dashboard_address=None)
            except Exception as exc:
                raise InputError(f"--dask local: cannot start a LocalCluster "
                                 f"({_one_line(exc)})") from None
            client = distributed.Client(cluster)
            if threads is None:
                threads = default_threads(jobs)
        else:
            try:
                client = distributed.Client(address, timeout=30)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"--dask {address}: cannot connect to the scheduler "
                                 f"({_one_line(exc)})") from None
        info = client.scheduler_info()
        note(f"dask: scheduler {info.get('address', address)}, "
             f"{len(info.get('workers', {}))} workers")
        slots: dict[str, int] = {}
        for addr, w in info.get("workers", {}).items():
            h = _host(addr)
            slots[h] = slots.get(h, 0) + int(w.get("nthreads", 1))
        stop_name = f"sphcli-stop-{uuid.uuid4().hex}"
        stop_event = distributed.Event(stop_name, client=client)
        futures = {client.submit(_dask_member, t.toml, t.path, t.source, threads, stop_name,
                                 slots, t.checkpoint_every, key=f"sphcli-{t.run_id}-{uuid.uuid4().hex[:6]}",
                                 pure=False): t
                   for t in tasks}
        stopping = False
        while futures:
            if should_stop() and not stopping:
                stopping = True
                stop_event.set()
                waiting = [f for f in futures if f.status == "pending"]
                # running ones stop themselves (within ~1 s) and report "interrupted"
                client.cancel([f for f in waiting if not _is_running(client, f)])
            try:
                done, _ = distributed.wait(list(futures), timeout=0.5,
                                           return_when="FIRST_COMPLETED")
            except TimeoutError:  # distributed raises instead of returning nothing
                continue
            for f in done:
                t = futures.pop(f)
                if f.status == "cancelled":
                    continue
                try:
                    res = f.result()
                except OutputInUse:  # another process writes this member: stop, exit 2
                    stop_event.set()
                    client.cancel(list(futures))
                    raise
                except Exception as exc:
                    res = {"status": "failed", "error": f"dask task failed ({_one_line(exc)})",
                           "pid": None, "host": None}
                on_result(t, res)
        client.close()
    finally:
        if cluster is not None:
            cluster.close()


def _is_running(client, fut) -> bool:
    try:
        processing = client.processing()
        return any(fut.key in keys for keys in processing.values())
    except Exception:
        return False


# --- the sweep ----------------------------------------------------------------------------

@dataclass
class SweepOutcome:
    manifest: object                 # manifest.Manifest
    ran: int                         # members run this time
    reused: int                      # members skipped (already complete)
    failed: list                     # manifest rows not completed
    interrupted: bool
    summary: list                    # paths written
    contact_sheet: object = None     # path or None


def run_sweep(members, out_dir, *, source: str = "", description: str = "", jobs: int = 1,
              threads: int | None = None, dask: str | None = None,
              should_stop: Callable[[], bool] = lambda: False,
              on_start: Callable[[int, int], None] | None = None,
              on_result: Callable[[dict], None] | None = None,
              note: Callable[[str], None] = lambda s: None,
              contact_sheet: bool = True, run: bool = True,
              checkpoint_every: int = 0) -> SweepOutcome:
    """Write the manifest, run every member not already complete, then summarise.

    `on_start(total, already_done)` and `on_result(row)` drive a progress display.
    `run=False` only writes the folder (manifest, member scenarios) and returns.
    `checkpoint_every`: each member saves its state every this many steps, so a member
    killed mid-run continues from there when the sweep is run again (a stopped member
    always does: a stop saves one).
    The sweep process owns the folder for the whole sweep (the claim file .sweep.lock in
    it): a second sweep of the folder is refused (OutputInUse, exit 2) before it runs.
    """
    from sphcli.io.h5md import IN_USE, OutputInUse, claim_output
    from sphcli.sweep.manifest import SWEEP_CLAIM, check_out_dir

    if jobs < 1:
        raise InputError(f"--jobs {jobs}: expected at least 1")
    try:
        check_out_dir(Path(out_dir))
    except InputError:
        _refuse_if_claimed(Path(out_dir) / SWEEP_CLAIM)
        raise
    try:
        claim = claim_output(Path(out_dir) / SWEEP_CLAIM)
    except OutputInUse:
        raise OutputInUse(f"{out_dir}: {IN_USE}") from None
    with claim:
        return _run_claimed(members, out_dir, source=source, description=description,
                            jobs=jobs, threads=threads, dask=dask, should_stop=should_stop,
                            on_start=on_start, on_result=on_result, note=note,
                            contact_sheet=contact_sheet, run=run,
                            checkpoint_every=checkpoint_every)


def _refuse_if_claimed(claim_path) -> None:
    """OutputInUse if a live process holds the sweep folder's claim: a sweep that owns the
    folder may not have written its manifest yet, and the folder's contents (runs/, no
    manifest.json) would otherwise refuse the second sweep with the wrong reason."""
    from sphcli.io.h5md import IN_USE, OutputInUse, claim_name, claim_output

    if not claim_name(claim_path).exists():
        return
    try:
        claim_output(claim_path, mkdir=False).release()
    except OutputInUse:
        raise OutputInUse(f"{claim_path.parent}: {IN_USE}") from None
    except OutputError:
        pass


def _run_claimed(members, out_dir, *, source, description, jobs, threads, dask, should_stop,
                 on_start, on_result, note, contact_sheet, run,
                 checkpoint_every) -> SweepOutcome:
    from sphcli.sweep.manifest import (
        RUNS_DIR,
        SCENARIOS_DIR,
        Manifest,
        check_out_dir,
        file_status,
        run_path,
    )
    from sphcli.sweep.summary import summary_rows, write_summary

    out_dir = Path(out_dir)
    check_out_dir(out_dir)
    manifest = Manifest(out_dir, members, source, description)
    tasks = []
    reused = 0
    for m in members:
        path = run_path(out_dir, m.run_id)
        status, _ = file_status(path, m.toml)
        if status == "completed":
            manifest.update(m.run_id, status="completed", reused=True)
            reused += 1
        else:
            tasks.append(Task(m.run_id, m.toml, str(path.resolve()), m.source,
                              checkpoint_every))
    (out_dir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    (out_dir / SCENARIOS_DIR).mkdir(parents=True, exist_ok=True)
    for m in members:
        p = out_dir / SCENARIOS_DIR / f"{m.run_id}.toml"
        if not p.exists() or p.read_text(encoding="utf-8") != m.toml:
            p.write_text(m.toml, encoding="utf-8")
    manifest.write()
    if not run:
        return SweepOutcome(manifest, 0, reused, [], False, [])
    if on_start is not None:
        on_start(len(members), reused)

    def done(task: Task, res: dict) -> None:
        worker = f"{res.get('host') or '?'}:{res.get('pid') or '?'}"
        manifest.update(task.run_id, status=res.get("status", "failed"),
                        error=res.get("error", ""), worker=worker, reused=False)
        manifest.rows[task.run_id]["pid"] = res.get("pid")
        if "resumed_from_step" in res:
            manifest.rows[task.run_id]["resumed_from_step"] = res["resumed_from_step"]
        manifest.write()
        if on_result is not None:
            on_result(manifest.rows[task.run_id])

    if tasks:
        if dask:
            run_dask(tasks, dask, jobs, threads, done, should_stop, note)
        elif jobs > 1 and len(tasks) > 1:
            run_pool(tasks, min(jobs, len(tasks)), threads or default_threads(jobs), done,
                     should_stop)
        else:
            run_serial(tasks, threads, done, should_stop)
    interrupted = bool(should_stop()) or any(
        r["status"] in ("pending", "interrupted") for r in manifest.rows.values())
    failed = [r for r in manifest.rows.values() if r["status"] != "completed"]
    ran = sum(1 for r in manifest.rows.values() if not r["reused"] and r["status"] != "pending")
    toml_by_id = {m.run_id: m.toml for m in members}
    written = write_summary(out_dir, summary_rows(manifest, toml_by_id))
    sheet = None
    if contact_sheet and not interrupted:
        sheet = make_contact_sheet(manifest, members, note)
    return SweepOutcome(manifest, ran, reused, failed, interrupted, written, sheet)


def make_contact_sheet(manifest, members, note: Callable[[str], None]):
    """contact_sheet.png: the last frame of each member that has a file, labelled."""
    try:
        from sphcli.render.api import contact_sheet
    except ImportError as exc:
        note(f"contact sheet skipped: the renderer is not available ({_one_line(exc)})")
        return None
    paths, labels = [], []
    for m in members:
        row = manifest.rows[m.run_id]
        path = manifest.out_dir / row["path"]
        if not path.exists():
            continue
        paths.append(path)
        labels.append(m.label if row["status"] == "completed" else f"{m.label} ({row['status']})")
    if not paths:
        return None
    per_series: dict[str, int] = {}
    for m in members:
        per_series[m.series] = per_series.get(m.series, 0) + 1
    columns = max(per_series.values()) if len(per_series) > 1 else None
    return contact_sheet(paths, labels, manifest.out_dir / "contact_sheet.png", columns=columns,
                         force=True)
