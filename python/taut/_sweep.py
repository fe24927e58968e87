"""Parameter sweeps on Dask distributed: ``taut.sweep(...)`` and ``taut sweep`` (docs/python.md).

``python3 -m taut sweep ...`` (taut/__main__.py: main() here) is what the command line ``taut sweep``
execs (apps/cli/sweep_launch.cpp);
``taut.sweep`` is the same function for Python. Each run is one Dask task that calls
``taut.run`` in the worker process (the loop of ``taut run``, so the same bits); the client alone
writes the results, so a worker that dies costs only the runs it held:

    DIR/runs/<id>/stats.json     the run's statistics JSON (taut run --stats)
    DIR/runs/<id>/result.json    the completion marker: the run's spec and its row
    DIR/runs/<id>/frame_*.obj    frames, only with formats (written by the worker: shared disk)
    DIR/sweep.csv                one row per run, written once at the end (temporary + rename)

A run whose result.json holds the same spec (scene text, overrides, formats) is not run again.
"""

import csv as _csv
import hashlib as _hashlib
import io as _io
import itertools as _itertools
import json as _json
import os as _os
import sys as _sys
import time as _time

import taut as _taut
from taut import InputError, SimulationError

# The summary columns of sweep.csv, in order (docs/python.md "Sweeps").
SUMMARY_COLUMNS = ("frames", "kinetic_energy", "potential_energy", "elastic_energy", "max_violation",
                   "mean_edge_strain", "contacts", "simulate_wall_s")
MARKER = "result.json"


def split_values(text):
    """``V1,V2,...`` split at the commas outside brackets, braces and quotes, so JSON arrays and
    objects are one value: ``[0,-9.81,0],[0,-1,0]`` is two values."""
    values, depth, quoted, start = [], 0, False, 0
    for i, c in enumerate(text):
        if quoted:
            if c == "\\":
                continue
            if c == '"' and text[i - 1] != "\\":
                quoted = False
        elif c == '"':
            quoted = True
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            values.append(text[start:i])
            start = i + 1
    values.append(text[start:])
    return values


def _value_text(value):
    """A Python value as the VALUE text of an override (JSON; a str is passed as it is, read as
    JSON else as a string, like --set)."""
    if isinstance(value, str):
        return value
    return _json.dumps(_taut._json_data(value, "--param", ""), separators=(",", ":"))


def parse_params(params):
    """``params`` as a list of (PATH, [VALUE text, ...]): a list of ``"PATH=V1,V2"`` strings
    (the command line's --param) or a dict {PATH: [values]}. InputError at ``--param ...``."""
    if isinstance(params, dict):
        items = []
        for path, values in params.items():
            if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
                raise InputError("--param " + str(path), "give a list of values")
            items.append((str(path), [_value_text(v) for v in values]))
    else:
        items = []
        for text in params:
            path, eq, rest = str(text).partition("=")
            if not eq or not path:
                raise InputError("--param " + str(text), "expected PATH=V1,V2,...")
            items.append((path, split_values(rest)))
    if not items:
        raise InputError("--param", "give at least one parameter (PATH=V1,V2,...)")
    seen = set()
    for path, values in items:
        if path in seen:
            raise InputError("--param " + path, "given twice")
        seen.add(path)
        if not values or any(v == "" for v in values):
            raise InputError("--param " + path, "an empty value (expected PATH=V1,V2,...)")
    return items


def run_id(assignments):
    """The run id: a hash of the parameter assignments (PATH, VALUE as canonical JSON), so the same
    values give the same id in every sweep and on every machine."""
    canon = []
    for path, text in assignments:
        try:
            value = _json.loads(text)
        except ValueError:
            value = text
        canon.append([path, value])
    digest = _hashlib.sha256(_json.dumps(canon, separators=(",", ":"), sort_keys=True).encode()).hexdigest()
    return "r" + digest[:12]


def combinations(items, zipped=False):
    """Every combination (cartesian, the first parameter slowest) or, zipped, the i-th values
    together. Each is a list of (PATH, VALUE text)."""
    paths = [p for p, _ in items]
    if zipped:
        lengths = {len(v) for _, v in items}
        if len(lengths) != 1:
            raise InputError("--zip", "every --param needs the same number of values (got %s)" %
                             ", ".join("%s: %d" % (p, len(v)) for p, v in items))
        rows = zip(*[v for _, v in items])
    else:
        rows = _itertools.product(*[v for _, v in items])
    return [list(zip(paths, r)) for r in rows]


def _write_atomic(path, text):
    """Writes ``text`` to ``path`` through a temporary file, fsync and rename: a reader (or a
    rerun after a crash) sees the old file or the whole new one."""
    tmp = path + ".tmp%d" % _os.getpid()
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        _os.fsync(f.fileno())
    _os.replace(tmp, path)


def _summary(stats):
    """The summary columns of a run from its stats JSON: the final frame's energies, mean edge
    strain and contacts, the largest max_violation over the frames."""
    frames = stats.get("frames", [])
    row = {k: "" for k in SUMMARY_COLUMNS}
    row["frames"] = len(frames)
    row["simulate_wall_s"] = stats.get("simulate_wall_s", "")
    if frames:
        last = frames[-1]
        for k in ("kinetic_energy", "potential_energy", "elastic_energy", "mean_edge_strain", "contacts"):
            row[k] = last.get(k, "")
        row["max_violation"] = max(f["max_violation"] for f in frames)
    return row


def run_task(spec):
    """One run, in a Dask worker: ``taut.run`` of the scene with the run's overrides, on
    ``spec["threads"]`` threads, frames (when formats are asked) into ``spec["frames_dir"]``.
    Returns (stats JSON text or None, exit status 0/1/2 as taut run's, error line, wall s). The
    taut errors are results; anything else raises, and Dask retries the task."""
    import tempfile
    start = _time.perf_counter()
    status, error, stats_text = 0, "", None
    with tempfile.TemporaryDirectory(prefix="taut-sweep-") as tmp:
        stats_path = _os.path.join(tmp, "stats.json")
        try:
            scene = _taut.Scene(_json.loads(spec["scene_text"]), spec["where"], spec["base_dir"])
            scene.override(*spec["overrides"])
            if spec["formats"]:
                _taut.run(scene, out=spec["frames_dir"], formats=spec["formats"], threads=spec["threads"],
                          stats=stats_path)
            else:
                _taut.run(scene, threads=spec["threads"], stats=stats_path)
        except InputError as e:
            status, error = 2, str(e)
        except SimulationError as e:
            status, error = 1, str(e)
        except MemoryError:
            status, error = 1, "out of memory: an allocation failed; make the scene smaller"
        if _os.path.exists(stats_path):
            with open(stats_path) as f:
                stats_text = f.read()
    return stats_text, status, error, _time.perf_counter() - start


class _Progress:
    """A progress bar on stderr, rewritten in place (terminals, or when asked)."""

    def __init__(self, total, enabled, stream=None):
        self.total, self.enabled, self.stream = total, enabled, stream or _sys.stderr
        self.start = _time.perf_counter()
        self.shown = False

    def update(self, done, failed, skipped, workers):
        if not self.enabled:
            return
        width = 30
        fill = width * done // self.total if self.total else width
        self.stream.write("\r\033[Ktaut: sweep: [%s%s] %d/%d runs (%d failed, %d skipped), %d workers, %.1f s" % (
            "#" * fill, "-" * (width - fill), done, self.total, failed, skipped, workers,
            _time.perf_counter() - self.start))
        self.stream.flush()
        self.shown = True

    def close(self):
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def local_cluster(workers):
    """A Dask cluster of ``workers`` processes on this machine (each a Nanny that restarts its
    worker if it dies, one thread each), every socket bound to 127.0.0.1, no dashboard.

    A SpecCluster, not LocalCluster: with ``dashboard_address=None`` LocalCluster (2022.12) still
    opens the scheduler's HTTP server (health and metrics routes) on 0.0.0.0:8787 and each
    worker's on 0.0.0.0; here they listen on 127.0.0.1 too."""
    import distributed
    http = {"dashboard": False, "dashboard_address": "127.0.0.1:0"}
    return distributed.SpecCluster(
        scheduler={"cls": distributed.Scheduler, "options": dict(http, host="127.0.0.1", port=0)},
        workers={i: {"cls": distributed.Nanny, "options": dict(http, host="127.0.0.1", nthreads=1, silence_logs=50)}
                 for i in range(int(workers))},
        silence_logs=50)


def _load_scene_source(scene):
    """(JSON text, where, base_dir) of a Scene, a .json file or a built-in name."""
    if isinstance(scene, _taut.Scene):
        return scene.to_json(), scene.where, scene.base_dir
    if isinstance(scene, (str, _os.PathLike)):
        return _taut._taut.read_scene_source(_os.fspath(scene))
    raise TypeError("expected a taut.Scene or a scene file / built-in name, got %s" % type(scene).__name__)


def sweep(scene, params, out, zip=False, frames=None, scheduler=None, workers=None, threads=1, formats=(),
          retries=2, progress=None, on_row=None):
    """Runs ``scene`` once per combination of ``params`` on Dask distributed and writes
    ``out/sweep.csv`` (one row per run) and ``out/runs/<id>/`` (stats.json, result.json; frames
    with ``formats``). Returns the rows as a list of dicts (the CSV's columns, numbers as numbers).

    ``params``: ``{"PATH": [V1, V2, ...]}`` or ``["PATH=V1,V2,...", ...]`` with PATH the dotted
    override syntax of ``taut run --set``; every combination (the first parameter slowest), or with
    ``zip=True`` the i-th values together. ``frames`` overrides the frame count first.
    ``scheduler``: the address of a running ``dask scheduler`` (``tcp://host:8786``) or a
    ``distributed.Client``; None starts a local cluster of ``workers`` processes (default: this
    machine's cores; ``local_cluster``) on 127.0.0.1 with no dashboard, closed at the end (a
    script that calls it so needs the ``if __name__ == "__main__":`` guard: Dask spawns its
    worker processes). Each run uses ``threads``
    threads (default 1: the parallelism is across runs). ``retries``: times a task that raised
    (not a taut error) is tried again; a task whose worker died is rescheduled by the scheduler
    (``distributed.scheduler.allowed-failures``, 3). ``progress``: a bar on stderr (None: when
    stderr is a terminal). ``on_row(row)`` is called on the client as each run finishes.

    A run whose ``out/runs/<id>/result.json`` holds the same scene, overrides and formats is not
    run again (resumable). Raises InputError before anything is written for a bad parameter
    (each value is validated alone on the scene), a zip of unequal lengths, an ``out`` that is not a
    directory, or a scheduler that cannot be reached. A run that fails is a row (``exit_status``
    1 or 2 and its ``error``), not an exception."""
    items = parse_params(params)
    text, where, base_dir = _load_scene_source(scene)
    if frames is not None and (isinstance(frames, bool) or int(frames) != frames):
        raise InputError("--frames", "must be an integer")
    base = ["frames=%d" % int(frames)] if frames is not None else []
    base_scene = _taut.Scene(_json.loads(text), where, base_dir)
    if base:
        base_scene.override(*base)
    base_scene.validate()
    # Each value alone on the scene: an unknown PATH or a value the scene format refuses is bad
    # input now (exit 2), before a cluster starts or a file is written.
    for path, values in items:
        for v in values:
            try:
                base_scene.copy().override(path + "=" + v).validate()
            except InputError as e:
                raise InputError("--param %s=%s" % (path, v), str(e)) from None
    combos = combinations(items, zip)
    if threads is None or int(threads) < 0:
        raise InputError("--threads", "must be >= 0 (0: all cores)")
    formats = list(formats or ())
    known = set(_taut.frame_formats())
    for f in formats:
        if f not in known:
            raise InputError("--format", "unknown frame format '%s' (available: %s)" % (f, ", ".join(sorted(known))))
    out = _os.fspath(out)
    if _os.path.exists(out) and not _os.path.isdir(out):
        raise InputError("--out " + out, "exists and is not a directory")
    if workers is not None and scheduler is not None:
        raise InputError("--workers", "applies to the local cluster only (the scheduler's workers are its own)")
    if workers is not None and int(workers) < 1:
        raise InputError("--workers", "must be >= 1")

    try:
        import distributed
    except ImportError:
        raise InputError("taut sweep", "needs Dask distributed for %s (Debian python3-distributed; "
                                       "scripts/install-deps.sh installs it)" % _sys.executable) from None

    scene_sha = _hashlib.sha256(text.encode()).hexdigest()
    runs = []
    ids = set()
    for combo in combos:
        rid = run_id(combo)
        if rid in ids:
            raise InputError("--param", "two combinations are the same run (%s): give each value once" %
                             ", ".join("%s=%s" % a for a in combo))
        ids.add(rid)
        overrides = base + ["%s=%s" % a for a in combo]
        runs.append({"id": rid, "combo": combo,
                     "key": {"scene_sha256": scene_sha, "where": where, "overrides": overrides, "formats": formats},
                     "spec": {"scene_text": text, "where": where, "base_dir": _os.path.abspath(base_dir),
                              "overrides": overrides, "formats": formats, "threads": int(threads),
                              "frames_dir": _os.path.abspath(_os.path.join(out, "runs", rid))}})

    # Connect before anything is written: an unreachable scheduler is bad input.
    own_cluster = None
    if scheduler is None:
        n = int(workers) if workers is not None else (_os.cpu_count() or 1)
        own_cluster = local_cluster(n)
        client = distributed.Client(own_cluster)
    elif isinstance(scheduler, distributed.Client):
        client = scheduler
    else:
        try:
            client = distributed.Client(str(scheduler), timeout=10)
        except (OSError, TimeoutError) as e:
            raise InputError("--scheduler " + str(scheduler), "cannot reach the scheduler (%s)" % e) from None

    try:
        return _sweep_on(client, runs, items, out, retries, progress, on_row)
    finally:
        if client is not scheduler:
            client.close()
        if own_cluster is not None:
            own_cluster.close()


def _row(run, items, status, error, wall_s, stats):
    row = {"id": run["id"]}
    for (path, _), (_, value) in zip(items, run["combo"]):
        row[path] = value
    row["exit_status"] = status
    row["wall_s"] = wall_s
    row.update(_summary(stats) if stats is not None else {k: "" for k in SUMMARY_COLUMNS})
    row["error"] = error
    return row


def _finished(run, run_dir):
    """The row in a complete result.json of the same spec, else None."""
    try:
        with open(_os.path.join(run_dir, MARKER)) as f:
            marker = _json.load(f)
    except (OSError, ValueError):
        return None
    return marker.get("row") if marker.get("key") == run["key"] else None


def _sweep_on(client, runs, items, out, retries, progress, on_row):
    import distributed
    runs_dir = _os.path.join(out, "runs")
    _os.makedirs(runs_dir, exist_ok=True)
    rows = {}
    skipped = failed = 0
    pending = []
    for run in runs:
        row = _finished(run, _os.path.join(runs_dir, run["id"]))
        if row is not None:
            rows[run["id"]] = row
            skipped += 1
            failed += row["exit_status"] != 0
        else:
            pending.append(run)
    bar = _Progress(len(runs), _sys.stderr.isatty() if progress is None else bool(progress))

    def workers():
        return len(client.scheduler_info().get("workers", {}))

    bar.update(len(rows), failed, skipped, workers())
    by_key = {}
    futures = []
    for run in pending:
        # The key names the run and its whole spec: a resubmitted run is the same task, and two
        # sweeps on one scheduler that share an id but not a spec (another frame count, another
        # DIR) are different tasks.
        spec_hash = _hashlib.sha256(_json.dumps(run["spec"], sort_keys=True).encode()).hexdigest()[:12]
        fut = client.submit(run_task, run["spec"], key="taut-run-%s-%s" % (run["id"], spec_hash), retries=retries)
        by_key[fut.key] = run
        futures.append(fut)
    for fut in distributed.as_completed(futures):
        run = by_key[fut.key]
        run_dir = _os.path.join(runs_dir, run["id"])
        _os.makedirs(run_dir, exist_ok=True)
        try:
            stats_text, status, error, wall_s = fut.result()
        except Exception as e:  # noqa: BLE001  the task raised past its retries, or its workers died
            if isinstance(e, distributed.KilledWorker):
                what = "lost: every worker that ran it died (distributed.scheduler.allowed-failures)"
            else:
                what = "%s: %s" % (type(e).__name__, (str(e).splitlines() or [""])[0])
            row = _row(run, items, 1, what, "", None)
            # No marker: the next sweep runs it again.
        else:
            stats = _json.loads(stats_text) if stats_text else None
            if stats_text:
                _write_atomic(_os.path.join(run_dir, "stats.json"), stats_text)
            row = _row(run, items, status, error, wall_s, stats)
            _write_atomic(_os.path.join(run_dir, MARKER), _json.dumps({"key": run["key"], "row": row}, indent=1) + "\n")
        rows[run["id"]] = row
        failed += row["exit_status"] != 0
        bar.update(len(rows), failed, skipped, workers())
        if on_row is not None:
            on_row(row)
        fut.release()
    bar.close()
    ordered = [rows[r["id"]] for r in runs]
    columns = ["id"] + [p for p, _ in items] + ["exit_status", "wall_s"] + list(SUMMARY_COLUMNS) + ["error"]
    buf = _io.StringIO()
    w = _csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for row in ordered:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    _write_atomic(_os.path.join(out, "sweep.csv"), buf.getvalue())
    return ordered


def main(argv=None):
    """``taut sweep`` (``python3 -m taut sweep``): exit 0 when every run succeeded, 1 when some
    failed (their rows say why), 2 for bad input (one line, nothing written)."""
    import argparse

    class Parser(argparse.ArgumentParser):
        def error(self, message):
            _sys.stderr.write("taut: error: command line: %s\n" % message)
            _sys.exit(2)

    p = Parser(prog="taut sweep")
    p.add_argument("scene")
    p.add_argument("--param", action="append", default=[])
    p.add_argument("--zip", action="store_true")
    p.add_argument("--frames", type=int)
    p.add_argument("--scheduler")
    p.add_argument("--workers", type=int)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--format", default="")
    p.add_argument("--retries", type=int, default=2)
    p.add_argument("--out", required=True)
    p.add_argument("--quiet", action="store_true")
    a = p.parse_args(argv)
    start = _time.perf_counter()
    try:
        rows = sweep(a.scene, a.param, a.out, zip=a.zip, frames=a.frames, scheduler=a.scheduler, workers=a.workers,
                     threads=a.threads, formats=[f for f in a.format.split(",") if f], retries=a.retries,
                     progress=False if a.quiet else None)
    except InputError as e:
        _sys.stderr.write("taut: error: %s\n" % e)
        return 2
    failed = [r for r in rows if r["exit_status"] != 0]
    if not a.quiet:
        print("taut: sweep: %d runs, %d failed, in %.2f s -> %s" % (
            len(rows), len(failed), _time.perf_counter() - start, _os.path.join(a.out, "sweep.csv")))
    for r in failed:
        _sys.stderr.write("taut: sweep: run %s failed (exit %s): %s\n" % (r["id"], r["exit_status"], r["error"]))
    return 1 if failed else 0

