"""taut sweep / taut.sweep on Dask distributed (docs/python.md "Sweeps"), run by ctest as
`python_sweep` with PYTHONPATH=build/python and TAUT=build/taut. One local cluster of two worker
processes on 127.0.0.1 (no dashboard) serves the whole module: Dask's process start is slow."""
import csv
import json
import os
import signal
import subprocess

import distributed  # Debian python3-distributed (scripts/install-deps.sh): missing, the test fails
import psutil  # a dependency of python3-distributed
import pytest

import taut


TAUT = os.environ.get("TAUT", "")
# Exact equality below: a sweep's run is taut.run, the loop of taut run, whose results do not
# depend on the thread count (docs/python.md "Same bits"), and the CSV writes repr(float), the
# shortest text that reads back as the same double.
SUMMARY = ("kinetic_energy", "potential_energy", "elastic_energy", "mean_edge_strain", "contacts")


@pytest.fixture(scope="module")
def cluster():
    c = taut._sweep.local_cluster(2)  # the sweep's own local cluster
    client = distributed.Client(c)
    workers = client.scheduler_info()["workers"]
    assert len(workers) == 2 and all(a.startswith("tcp://127.0.0.1:") for a in workers)
    assert c.scheduler_address.startswith("tcp://127.0.0.1:")
    # every socket listening in the scheduler's process (this one) and the workers' is on 127.0.0.1
    pids = [os.getpid()] + list(client.run(os.getpid).values())
    listening = [conn.laddr for pid in pids for conn in psutil.Process(pid).connections(kind="inet")
                 if conn.status == psutil.CONN_LISTEN]
    assert len(listening) >= 4 and all(a.ip == "127.0.0.1" for a in listening), listening
    yield c, client
    client.close()
    c.close()


def serial_stats(tmp, scene, frames, assignments):
    """`taut run` of the same run, one process, its own threads: the stats JSON."""
    stats = os.path.join(tmp, "serial-%d.json" % abs(hash(tuple(assignments))))
    cmd = [TAUT, "run", scene, "--frames", str(frames), "--quiet", "--out", os.path.join(tmp, "serial-out"),
           "--stats", stats]
    for a in assignments:
        cmd += ["--set", a]
    r = subprocess.run(cmd, capture_output=True, text=True)
    with open(stats) as f:
        return r.returncode, json.load(f)


def check_against_serial(tmp, scene, frames, rows, paths):
    for row in rows:
        code, stats = serial_stats(str(tmp), scene, frames, ["%s=%s" % (p, row[p]) for p in paths])
        assert row["exit_status"] == code
        last = stats["frames"][-1]
        for k in SUMMARY:
            assert row[k] == last[k], (row["id"], k)
        assert row["max_violation"] == max(f["max_violation"] for f in stats["frames"])
        assert row["frames"] == len(stats["frames"])


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


PARAMS = {"solver.iterations": [5, 20], "solver.substeps": [1, 2]}
PATHS = list(PARAMS)


def test_a_2x2_sweep_equals_serial_taut_run(cluster, tmp_path):
    _, client = cluster
    out = tmp_path / "sweep"
    rows = taut.sweep("rope", PARAMS, out, frames=20, scheduler=client)
    assert [(r["solver.iterations"], r["solver.substeps"]) for r in rows] == [("5", "1"), ("5", "2"), ("20", "1"),
                                                                            ("20", "2")]
    assert len({r["id"] for r in rows}) == 4 and all(r["exit_status"] == 0 and r["error"] == "" for r in rows)
    check_against_serial(tmp_path, "rope", 20, rows, PATHS)
    # the CSV holds the same numbers, and each run's stats.json is taut run's (but for wall times)
    csv_rows = read_csv(out / "sweep.csv")
    assert [r["id"] for r in csv_rows] == [r["id"] for r in rows]
    for c, r in zip(csv_rows, rows):
        assert float(c["kinetic_energy"]) == r["kinetic_energy"] and int(c["exit_status"]) == 0
        with open(out / "runs" / r["id"] / "stats.json") as f:
            mine = json.load(f)
        _, serial = serial_stats(str(tmp_path), "rope", 20, ["%s=%s" % (p, r[p]) for p in PATHS])
        strip = [{k: v for k, v in fr.items() if k not in ("wall_ms", "collide_ms")} for fr in mine["frames"]]
        assert strip == [{k: v for k, v in fr.items() if k not in ("wall_ms", "collide_ms")} for fr in serial["frames"]]
    # the ids depend on the values alone
    again = taut.sweep("rope", {"solver.substeps": [2], "solver.iterations": [20]}, tmp_path / "other", frames=20,
                       scheduler=client)
    assert again[0]["id"] != rows[3]["id"]  # another parameter order is another assignment list
    assert taut._sweep.run_id([("solver.iterations", "20"), ("solver.substeps", "2")]) == rows[3]["id"]


def test_a_rerun_skips_finished_runs(cluster, tmp_path):
    _, client = cluster
    out = tmp_path / "sweep"
    first = taut.sweep("rope", PARAMS, out, frames=10, scheduler=client)
    markers = {r["id"]: os.stat(out / "runs" / r["id"] / "result.json").st_mtime_ns for r in first}
    ran = []
    second = taut.sweep("rope", PARAMS, out, frames=10, scheduler=client, on_row=ran.append)
    assert ran == [] and second == first
    assert {r["id"]: os.stat(out / "runs" / r["id"] / "result.json").st_mtime_ns for r in first} == markers
    # one more value: only its two runs run; another frame count is another spec: every run again
    more = dict(PARAMS, **{"solver.iterations": [5, 20, 40]})
    third = taut.sweep("rope", more, out, frames=10, scheduler=client, on_row=ran.append)
    assert sorted(r["id"] for r in ran) == sorted(r["id"] for r in third if r["solver.iterations"] == "40")
    assert len(read_csv(out / "sweep.csv")) == 6
    ran.clear()
    taut.sweep("rope", PARAMS, out, frames=11, scheduler=client, on_row=ran.append)
    assert len(ran) == 4


def test_a_killed_worker_costs_only_its_runs(cluster, tmp_path):
    """A worker process killed (SIGKILL) while it holds a run: the scheduler gives the run to the
    other worker (its nanny restarts the dead one); every row arrives once and equals taut run's."""
    c, client = cluster
    params = {"objects.0.segments": [300, 301, 302], "solver.iterations": [40, 41]}
    killed = {}

    def kill_a_busy_worker(row):
        if killed:
            return
        busy = {w: keys for w, keys in client.processing().items() if keys}
        assert busy, "no worker holds a run: make the runs longer"
        worker, keys = next(iter(busy.items()))
        pid = client.run(os.getpid, workers=[worker])[worker]
        os.kill(pid, signal.SIGKILL)
        killed.update(worker=worker, keys=list(keys), pid=pid)

    rows = taut.sweep("rope", params, tmp_path / "sweep", frames=150, scheduler=client, on_row=kill_a_busy_worker)
    assert killed and killed["keys"]
    assert len(rows) == 6 and len({r["id"] for r in rows}) == 6
    assert all(r["exit_status"] == 0 for r in rows), [r["error"] for r in rows]
    assert len(read_csv(tmp_path / "sweep" / "sweep.csv")) == 6
    check_against_serial(tmp_path, "rope", 150, rows, list(params))
    client.wait_for_workers(2, timeout=30)  # the nanny's new worker, for the tests after this one


def test_a_failing_run_is_a_row(cluster, tmp_path):
    """The CLI's blow-up fixture (tests/cli/test_cli.sh): a gravity of 1e307 m/s^2 overflows the
    rope. That run is exit 1 with its error; the other run's row is whole; the sweep exits 1."""
    c, _ = cluster
    out = tmp_path / "sweep"
    r = subprocess.run([TAUT, "sweep", "rope", "--param", "gravity=[0,-9.81,0],[0,-1e307,0]", "--param", "dt=1",
                        "--frames", "12", "--scheduler", c.scheduler_address, "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    rows = read_csv(out / "sweep.csv")
    assert [row["gravity"] for row in rows] == ["[0,-9.81,0]", "[0,-1e307,0]"]
    assert rows[0]["exit_status"] == "0" and rows[0]["error"] == ""
    assert rows[1]["exit_status"] == "1" and "non-finite" in rows[1]["error"] and rows[1]["error"].startswith("builtin:rope")
    code, stats = serial_stats(str(tmp_path), "rope", 12, ["gravity=[0,-1e307,0]", "dt=1"])
    assert code == 1 and int(rows[1]["frames"]) == len(stats["frames"])
    assert "run %s failed" % rows[1]["id"] in r.stderr


def test_the_cli_on_its_own_local_cluster(tmp_path):
    """taut sweep with no --scheduler: its own local cluster (2 workers here), the same rows."""
    out = tmp_path / "sweep"
    r = subprocess.run([TAUT, "sweep", "rope", "--param", "solver.iterations=5,20", "--param", "solver.substeps=1,2",
                        "--frames", "20", "--workers", "2", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "4 runs, 0 failed" in r.stdout
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 4
    typed = [dict(row, exit_status=int(row["exit_status"]), frames=int(row["frames"]), contacts=int(row["contacts"]),
                  **{k: float(row[k]) for k in SUMMARY if k != "contacts"}, max_violation=float(row["max_violation"]))
             for row in rows]
    check_against_serial(tmp_path, "rope", 20, typed, PATHS)


@pytest.mark.parametrize("args, where", [
    (["--param", "objects.0.nosuch=1,2"], "--param objects.0.nosuch=1: "),
    (["--param", "solver.iterations=5,-1"], "--param solver.iterations=-1: "),
    (["--param", "solver.iterations"], "--param solver.iterations: expected PATH=V1,V2,..."),
    (["--param", "solver.iterations=5,,6"], "--param solver.iterations: an empty value"),
    (["--param", "solver.iterations=5,6", "--param", "solver.substeps=1", "--zip"], "--zip: every --param"),
    (["--param", "solver.iterations=5", "--frames", "-1"], "frames"),
])
def test_bad_input_is_exit_2_with_one_line_and_nothing_written(tmp_path, args, where):
    out = tmp_path / "sweep"
    r = subprocess.run([TAUT, "sweep", "rope", "--out", str(out)] + args, capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("taut: error: ") and where in lines[0], r.stderr
    assert not out.exists()


def test_the_progress_bar(cluster, tmp_path, capsys):
    _, client = cluster
    taut.sweep("rope", {"solver.iterations": [3, 4]}, tmp_path / "s", frames=5, scheduler=client, progress=True)
    err = capsys.readouterr().err
    assert "taut: sweep: [" in err and "2/2 runs (0 failed, 0 skipped), 2 workers" in err and err.endswith("\n")


def test_without_the_module_or_dask_one_line_exit_2(tmp_path):
    """taut sweep finds the module beside the executable only (build tree or prefix); and the
    module without Dask says which package to install. Nothing is written either way."""
    import shutil
    alone = tmp_path / "bin" / "taut"
    alone.parent.mkdir()
    shutil.copy(TAUT, alone)
    out = tmp_path / "sweep"
    r = subprocess.run([str(alone), "sweep", "rope", "--param", "solver.iterations=2,3", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "is not beside this executable" in r.stderr
    # a distributed that fails to import, ahead of the real one on PYTHONPATH
    fake = tmp_path / "fake" / "distributed"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('no Dask here')\n")
    env = dict(os.environ, PYTHONPATH=str(fake.parent))
    r = subprocess.run([TAUT, "sweep", "rope", "--param", "solver.iterations=2,3", "--out", str(out)],
                       capture_output=True, text=True, env=env)
    lines = r.stderr.splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("taut: error: taut sweep: needs Dask distributed for ") and "python3-distributed" in lines[0]
    assert not out.exists()


def test_frames_when_asked_are_taut_runs(cluster, tmp_path):
    """formats=["obj"] (--format obj): each run's frames in runs/<id>/, byte for byte taut run's."""
    _, client = cluster
    rows = taut.sweep("rope", {"solver.iterations": [3, 7]}, tmp_path / "s", frames=4, scheduler=client,
                      formats=["obj"])
    for r in rows:
        serial = tmp_path / ("serial-" + r["id"])
        subprocess.run([TAUT, "run", "rope", "--frames", "4", "--set", "solver.iterations=" + r["solver.iterations"],
                        "--quiet", "--out", str(serial)], check=True)
        mine = tmp_path / "s" / "runs" / r["id"]
        for f in range(5):
            name = "frame_%04d.obj" % f
            assert (mine / name).read_bytes() == (serial / name).read_bytes(), name
    with pytest.raises(taut.InputError) as e:
        taut.sweep("rope", {"solver.iterations": [3]}, tmp_path / "t", scheduler=client, formats=["nosuch"])
    assert e.value.where == "--format" and not (tmp_path / "t").exists()
