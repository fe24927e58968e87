"""The Python module (docs/python.md), run by ctest as `python` (tests/CMakeLists.txt) with
PYTHONPATH=build/python, TAUT=build/taut and SRC=the source tree."""
import gc
import inspect
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import taut

TAUT = os.environ.get("TAUT", "")
SRC = os.environ.get("SRC", os.path.join(os.path.dirname(__file__), "..", ".."))
EPS = np.finfo(np.float64).eps


def read_obj_vertices(path):
    """The `v` records of an OBJ frame. taut writes the shortest text that reads back exactly
    (std::to_chars), so float() gives the state's own doubles."""
    with open(path) as f:
        return np.array([[float(t) for t in line.split()[1:4]] for line in f if line.startswith("v ")])


def same_bits(a, b):
    a, b = np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def rope_free():
    """The built-in rope without its pin: a free body."""
    scene = taut.load_scene("rope", overrides=["frames=20"])
    del scene.data["objects"][0]["pin"]
    return scene


# --- The module, its documentation -------------------------------------------------------------


def documented(value):
    doc = (getattr(value, "__doc__", None) or "").strip()
    if isinstance(value, property):
        return bool(doc)
    # pybind11 starts a function's __doc__ with its signature line: the text must follow it.
    first, _, rest = doc.partition("\n")
    if "(" in first and "->" in first:
        return bool(rest.strip())
    return bool(doc)


def test_every_public_name_is_documented():
    undocumented = []
    for name in taut.__all__:
        obj = getattr(taut, name)
        if name == "__version__":
            assert isinstance(obj, str) and obj.count(".") == 2
            continue
        if not documented(obj):
            undocumented.append(name)
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            for member, value in vars(obj).items():
                if not member.startswith("_") and not documented(value):
                    undocumented.append(name + "." + member)
    assert undocumented == []
    doc = taut.Solver.step.__doc__
    assert "step pipeline" in doc and "GIL" in doc and "SimulationError" in doc


def test_step_releases_the_gil():
    """While one thread is inside a long step, another runs Python: with the GIL held it could run
    at most about one switch interval (5 ms) of that window (a GIL-holding sorted() of similar
    length: 3.6 ms of 178 ms); released, it runs through it (measured 96 %). Asked: a quarter, so
    that a loaded machine descheduling the spinning thread does not fail it. 300 iterations: a
    step of ~0.3 s, well above the 0.1 s needed to tell (100 took 0.097 s on a fast run)."""
    import threading
    import time
    scene = taut.load_scene("hanging_cloth", ["solver.iterations=300"])
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    window = []

    def work():
        t0 = time.perf_counter()
        solver.step(model, state, threads=1)
        window.extend([t0, time.perf_counter()])

    ticks = []
    worker = threading.Thread(target=work)
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join()
    t0, t1 = window
    inside = [t for t in ticks if t0 < t < t1]
    assert t1 - t0 > 0.1, "the step was too short to tell (%.3f s)" % (t1 - t0)
    assert inside and inside[-1] - inside[0] > 0.25 * (t1 - t0)


# --- Same bits as `taut run` -------------------------------------------------------------------


@pytest.mark.parametrize("name,frames,threads", [("rope", 60, 0), ("hanging_cloth", 30, 1), ("flag", 40, 0)])
def test_stepping_gives_the_bits_of_taut_run(tmp_path, name, frames, threads):
    """Stepping from Python with the scene's defaults writes nothing different from `taut run`:
    every frame's positions equal the CLI's frame files bit for bit. The cloth steps on one thread
    here and on every core in the CLI (colour-sorted sweeps: the same bits for any count). The
    flag's pins move on a keyed path, which reads the state's time: with the clock t0 + dt
    instead of step_frame's exact f * dt its frames differ from frame 7 on (by 7e-16 m)."""
    assert TAUT, "TAUT (the taut executable) is not set"
    out = tmp_path / "cli"
    subprocess.run([TAUT, "run", name, "--frames", str(frames), "--out", str(out), "--quiet"], check=True)
    scene = taut.load_scene(name, overrides=["frames=%d" % frames])
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    assert same_bits(state.position, read_obj_vertices(out / "frame_0000.obj"))
    for f in range(1, frames + 1):
        report = solver.step(model, state, threads=threads)
        assert report.status == "ok" and state.frame == f
        assert same_bits(state.position, read_obj_vertices(out / ("frame_%04d.obj" % f))), "frame %d differs" % f
    # The run loop from Python (taut.run) is the same loop again.
    r = taut.run(scene, positions=True)
    assert r["positions"].shape == (frames + 1, model.particle_count, 3)
    assert same_bits(r["positions"][-1], state.position)
    assert r["frame"].tolist() == list(range(frames + 1))


def test_run_writes_the_frames_of_taut_run(tmp_path):
    subprocess.run([TAUT, "run", "rope", "--frames", "10", "--out", str(tmp_path / "cli"), "--quiet"], check=True)
    r = taut.run(taut.load_scene("rope", ["frames=10"]), out=tmp_path / "py", stats=tmp_path / "stats.json")
    for f in range(11):
        name = "frame_%04d.obj" % f
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert len(stats["frames"]) == 10
    # Energies per frame, as the stats report them (frame 0 first in the arrays).
    ke = [fr["kinetic_energy"] for fr in stats["frames"]]
    assert r["kinetic_energy"][1:].tolist() == ke  # the stats JSON writes doubles that read back exactly
    assert r["kinetic_energy"][0] == 0.0 and r["particles"] == 21


# --- numpy views ---------------------------------------------------------------------------------


def test_position_is_a_view_that_keeps_its_state_alive():
    model = taut.build_model("rope")
    state = taut.initial_state(model)
    p = state.position
    assert p.shape == (21, 3) and p.dtype == np.float64 and p.strides == (24, 8) and p.flags.writeable
    assert p.base is state and np.shares_memory(p, state.position)
    address = p.ctypes.data
    solver = taut.make_solver("rope", model)
    for _ in range(3):
        solver.step(model, state)
    assert state.position.ctypes.data == address  # the step moved no storage: no copy per step
    assert same_bits(p, state.position)
    orphan = taut.initial_state(model).position  # its State lives on as the view's base
    gc.collect()
    assert same_bits(orphan, model.rest_position)
    assert not model.rest_position.flags.writeable  # the model is immutable


def test_a_numpy_write_to_position_is_seen_by_the_next_step():
    """A rigid translation d written into a free rope (constraints stay satisfied) moves the next
    step's result by d: x' = x + d + (the same step), to rounding (|x| ~ 2 m, so 8 eps |x|)."""
    scene = rope_free()
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    a = taut.initial_state(model)
    solver.step(model, a)  # moving: v != 0
    b = a.copy()
    d = np.array([0.25, -0.5, 0.125])
    b.position[:] += d  # in place, through the view
    assert same_bits(b.position, a.position + d)
    solver.step(model, a)
    solver.step(model, b)
    assert np.abs(b.position - (a.position + d)).max() <= 8 * EPS * 4
    assert np.abs(b.position - a.position).min() > 0.1  # it really started from the written positions
    # A velocity written through its view is seen too: the whole rope then moves with it.
    c = a.copy()
    c.velocity[:] = (1.0, 0.0, 0.0)
    x0 = c.position.copy()
    solver.step(model, c)
    shift = (c.position - x0)[:, 0]
    np.testing.assert_allclose(shift, scene.dt, rtol=1e-9)  # free rope, no x-forces: x += dt * 1 m/s


def test_assigning_arrays_copies_into_the_state_and_checks_the_shape():
    model = taut.build_model("rope")
    state = taut.initial_state(model)
    view = state.position
    state.position = np.zeros((21, 3))
    assert not view.any()  # the old view sees it: same storage
    with pytest.raises(taut.InputError) as e:
        state.position = np.zeros((20, 3))
    assert e.value.where == "state.position"


def test_external_force_balancing_gravity_holds_a_free_body_still():
    """f = -m g on every particle: y = x + h v + h^2 (g + f/m) = x, so a free rope at rest stays
    (to rounding: |g + f/m| <= 2 eps |g| per substep)."""
    scene = rope_free()
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    assert state.controls.external_force is None
    state.controls.external_force = -model.mass[:, None] * model.gravity[None, :]
    for _ in range(10):
        solver.step(model, state)
    assert np.abs(state.position - model.rest_position).max() < 1e-12
    with pytest.raises(taut.InputError):
        state.controls.external_force = None  # would free storage a view may hold
    state.controls.external_force[:] = 0  # forces off: it falls
    solver.step(model, state)
    assert state.velocity[:, 1].max() < -0.1


# --- Controls: moving pins ----------------------------------------------------------------------


def test_a_moving_hard_pin_target_set_from_python_is_followed():
    """The rope's hard pin (particle 0) driven on a circle: each frame it ends exactly at its
    target (x = start + 1.0 (target - start): at most one rounding of each, 4 eps |x|) and the
    rope follows it: the first segment keeps its rest length 0.05 m within 10 % (measured: 7.4 %
    at most, the strain of 20 unconverged XPBD iterations under a drag at 1.9 m/s; 3.5 % when the
    pin stays put)."""
    scene = taut.load_scene("rope")
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    assert model.kinematic.tolist() == [0]
    start = model.rest_position[0].copy()
    for f in range(1, 61):
        angle = 2 * np.pi * f / 60
        target = start + 0.3 * np.array([np.sin(angle), 0.0, 1.0 - np.cos(angle)])
        state.controls.kinematic_target[0] = target
        solver.step(model, state)
        assert np.abs(state.position[0] - target).max() <= 4 * EPS * np.abs(target).max()
        assert abs(np.linalg.norm(state.position[1] - state.position[0]) - 0.05) < 0.1 * 0.05
    assert np.linalg.norm(state.position[20] - model.rest_position[20]) > 0.1  # the rope moved


def test_a_moving_compliant_pin_target_set_from_python_is_the_scenes_own_motion():
    """A compliant pin on the rope's end moved from Python along a path gives the same bits as the
    same path keyed in the scene (`pin.motion`): with one substep the pipeline holds either target
    over the step, and a one-particle pin's pose is centroid + translate, computed here the same
    way. The end then settles at its target within compliance x the rope's weight (0.1 kg x g x
    1e-5 m/N = 1e-5 m), doubled for the unconverged iterations."""
    path = {"time": 1.0, "translate": [-0.3, 0.2, 0.0]}
    base = taut.load_scene("rope", ["frames=90", "solver.substeps=1", "damping=2"])
    base.data["objects"][0]["pin"] = [{"indices": [0]}, {"indices": [20], "compliance": 1e-5}]
    keyed = base.copy()
    keyed.data["objects"][0]["pin"][1]["motion"] = [{"time": 0.0}, path]

    def trajectory(scene, drive):
        model = taut.build_model(scene)
        solver = taut.make_solver(scene, model)
        state = taut.initial_state(model)
        out = []
        for _ in range(scene.frames):
            if drive:
                t = state.time + scene.dt  # the step's end, as the pipeline computes it
                s = min(t / path["time"], 1.0)
                # PinMotion::apply for one particle: centroid (= its target) + T, T = s translate
                state.controls.pin_target[0] = model.rest_position[20] + \
                    (np.array(path["translate"]) if s >= 1.0 else s * np.array(path["translate"]))
            solver.step(model, state)
            out.append(state.position.copy())
        return model, state, np.array(out)

    model, state, driven = trajectory(base, True)
    _, _, keyed_run = trajectory(keyed, False)
    assert model.pin_particle.tolist() == [20]
    assert same_bits(driven, keyed_run)
    target = model.rest_position[20] + path["translate"]
    assert np.array_equal(state.controls.pin_target[0], target)
    weight = 0.1 * 9.81
    assert np.linalg.norm(state.position[20] - target) < 2 * 1e-5 * weight


# --- Errors --------------------------------------------------------------------------------------


def test_input_errors_carry_where():
    def where_of(call):
        with pytest.raises(taut.InputError) as e:
            call()
        assert isinstance(e.value, ValueError) and e.value.message and str(e.value).startswith(e.value.where)
        return e.value.where

    assert where_of(lambda: taut.load_scene("no_such_scene.json")) == "no_such_scene.json"
    assert where_of(lambda: taut.load_scene("rope", ["objects.0.material.young=-1"])) == \
        "builtin:rope:objects[0].material.young"
    assert where_of(lambda: taut.load_scene("rope", ["nonsense"])) == "--set nonsense"
    scene = taut.load_scene("rope")
    scene.data["dt"] = -1
    assert where_of(lambda: taut.build_model(scene)) == "builtin:rope:dt"
    scene = taut.load_scene("rope")
    scene.data["gravity"][1] = float("nan")
    assert where_of(lambda: taut.build_model(scene)) == "builtin:rope:gravity[1]"
    scene = taut.load_scene("rope")
    scene.data["objects"][0]["segmnts"] = 3  # a key nobody reads
    assert where_of(scene.validate).startswith("builtin:rope:objects[0]")
    drape = taut.load_scene("drape", ["solver.name=fast-projection"])  # hard constraints only: its springs are refused
    assert where_of(lambda: taut.make_solver(drape, taut.build_model(drape))).endswith("solver.name")
    rope = taut.build_model("rope")
    cloth = taut.build_model("hanging_cloth")
    solver = taut.make_solver("rope", rope)
    assert where_of(lambda: solver.step(cloth, taut.initial_state(rope))) == "state"
    assert where_of(lambda: solver.step(rope, taut.initial_state(rope), dt=0.0)) == "dt"
    # numpy values are accepted in the data and a scene made from scratch parses too
    scene = taut.Scene({"name": "one", "frames": 2, "gravity": np.array([0.0, -1.0, 0.0]),
                        "objects": [{"name": "r", "type": "rope", "segments": 2}]})
    assert taut.build_model(scene).particle_count == 3


BLOWUP = {"name": "blowup", "dt": 1, "frames": 12, "gravity": [0, -1e307, 0],
          "solver": {"name": "xpbd", "iterations": 1, "substeps": 1},
          "objects": [{"name": "anchor", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 1,
                       "pin": {"indices": [0, 1]}},
                      {"name": "stone", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 1}]}


def test_simulation_errors_carry_where(tmp_path):
    """The fixture of tests/cli/test_cli.sh: a gravity of 1e307 m/s^2 overflows a free stone."""
    scene = taut.Scene(BLOWUP, where="blowup.json")
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    with pytest.raises(taut.SimulationError) as e:
        for _ in range(12):
            solver.step(model, state)
    assert isinstance(e.value, RuntimeError)
    assert e.value.where == "blowup.json"
    assert "object 'stone'" in e.value.message and "frame %d" % state.frame in e.value.message
    state = taut.initial_state(model)
    reports = [solver.step(model, state, check=False) for _ in range(12)]
    bad = [r for r in reports if r.status == "non_finite"]
    assert bad and not bad[0].ok and bad[0].bad_particle == 2  # the stone's first particle
    with pytest.raises(taut.SimulationError) as e:
        taut.run(scene, out=tmp_path / "out", stats=tmp_path / "stats.json")
    assert e.value.where == "blowup.json" and "stone" in e.value.message
    assert (tmp_path / "out" / "frame_0001.obj").exists() and (tmp_path / "stats.json").exists()


# --- Diagnostics, residuals, compare -------------------------------------------------------------


def test_diagnostics_and_residuals_are_those_of_taut_run():
    scene = taut.load_scene("rope", ["frames=5"])
    r = taut.run(scene)
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    with pytest.raises(taut.InputError):
        solver.residuals(model, state, solver.step(taut.build_model(scene), state.copy()))  # another model
    for _ in range(5):
        report = solver.step(model, state)
    solver.residuals(model, state, report)
    d = taut.diagnostics(model, state, report)
    for key in ("kinetic_energy", "potential_energy", "elastic_energy", "residual", "mean_edge_strain", "contacts"):
        assert d[key] == r[key][-1], key
    assert same_bits(d["center_of_mass"], r["center_of_mass"][-1])


def test_contacts_are_the_step_reports(tmp_path):
    """The stats' and taut.run's per-frame contacts are the StepReport's of that frame's step
    (0 at frame 0, before any step): the drape's cloth meets its sphere from frame 13 on."""
    scene = taut.load_scene("drape", ["frames=16"])
    r = taut.run(scene, stats=tmp_path / "stats.json")
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    reports = [solver.step(model, state).contacts for _ in range(16)]
    assert r["contacts"].tolist() == [0] + reports and max(reports) > 0
    with open(tmp_path / "stats.json") as f:
        assert [fr["contacts"] for fr in json.load(f)["frames"]] == reports
    assert taut.diagnostics(model, state)["contacts"] == 0  # no report: none counted


def test_adaptive_substeps_are_the_step_reports(tmp_path):
    """With solver.max_substeps each step reports the substeps it took, as the stats' frames do:
    shell_drop's torus takes one a frame while it falls alone and more once the ground is in reach."""
    scene = taut.load_scene("shell_drop", ["frames=30"])
    taut.run(scene, stats=tmp_path / "stats.json")
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    reports = [solver.step(model, state) for _ in range(30)]
    counts = [r.substeps for r in reports]
    assert counts[0] >= 1 and counts[-1] > counts[0] and all(r.warning_names == [] for r in reports)
    with open(tmp_path / "stats.json") as f:
        stats = json.load(f)
    assert [fr["substeps"] for fr in stats["frames"]] == counts
    assert stats["solver"]["max_substeps"] == 64


def test_compare_returns_arrays():
    """More iterations bring XPBD closer to Newton's exact step (median relative error falls)."""
    c = taut.compare("rope", solvers=["xpbd"], frames=2, iterations=[1, 20])
    assert c["solvers"] == ["xpbd"] and c["iterations"] == [1, 20]
    assert c["rows"]["solver"] == ["xpbd"] * 4 and c["rows"]["rel_error"].shape == (4,)
    assert any("substeps" in n for n in c["notes"])
    s = c["summary"]
    assert s["median_rel_error"][1] < s["median_rel_error"][0]
    assert c["reference_positions"].shape == (3, 21, 3)


# --- Leaks ---------------------------------------------------------------------------------------


def resident_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_no_leak_over_10k_steps():
    """10 000 steps, each also reading the views, the controls and the diagnostics. References:
    every view holds its State, so a leaked view shows as a State reference count that grows; the
    counts must not change at all. Memory: a leak of anything a step touches would cost at least
    its smallest object per step, 10 000 x (a numpy view's 112-byte header, or the 504 bytes of the
    21 positions) >= 1.1 MB; the bound, 1 MiB of resident growth after 1000 warm-up steps, is
    below that and above the allocator's noise (malloc and pymalloc keep freed blocks)."""
    scene = taut.load_scene("rope")
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)

    def steps(n):
        for f in range(n):
            report = solver.step(model, state)
            state.controls.kinematic_target[0] = model.rest_position[0] + (0.0, 0.0, 1e-4 * (f % 100))
            state.position[0]
            state.velocity.sum()
            taut.diagnostics(model, state, report)

    steps(1000)
    gc.collect()
    refs = [sys.getrefcount(o) for o in (state, model, solver)]
    before = resident_bytes()
    steps(10000)
    gc.collect()
    grown = resident_bytes() - before
    assert [sys.getrefcount(o) for o in (state, model, solver)] == refs
    assert grown < 1 << 20, "resident memory grew by %d bytes over 10 000 steps" % grown


# --- The example ---------------------------------------------------------------------------------


def test_example_runs_headless(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("DISPLAY", None)
    script = os.path.join(SRC, "examples", "python", "energies.py")
    p = subprocess.run([sys.executable, script, "--frames", "60", "--out", str(tmp_path)], env=env,
                       capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr
    png = tmp_path / "energies.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000
    assert "rope" in p.stdout and "cloth" in p.stdout
