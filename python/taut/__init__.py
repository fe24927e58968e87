"""taut from Python: load a scene, build its model, step it with numpy arrays (docs/python.md).

    import taut
    scene = taut.load_scene("rope", overrides=["frames=60"])
    scene.data["objects"][0]["material"]["young"] = 1e6      # the scene is editable JSON data
    model = taut.build_model(scene)
    solver = taut.make_solver(scene, model)
    state = taut.initial_state(model)
    for f in range(scene.frames):
        report = solver.step(model, state)                    # the step pipeline; GIL released
        x = state.position                                    # (n, 3) float64 view, no copy

The scene is the scene file's JSON as Python data (dicts, lists, numbers, strings), validated by
the same C++ parser as ``taut run`` whenever it is used, so an edit is checked exactly like a
file and errors name the JSON path (``taut.InputError.where``). Model, State, Solver and the
step are the C++ objects themselves (taut._taut).
"""

import json as _json
import math as _math
import os as _os

from . import _taut
from ._taut import (  # noqa: F401  (re-exported)
    Controls,
    InputError,
    Model,
    ObjectRange,
    SceneDesc,
    SimulationError,
    Solver,
    State,
    StepReport,
    TautError,
    __version__,
    diagnostics,
    frame_formats,
    initial_state,
    scheme_list,
    solver_list,
)

__all__ = [
    "Scene", "load_scene", "builtin_scenes", "build_model", "make_solver", "initial_state", "run", "compare",
    "sweep", "diagnostics", "solver_list", "scheme_list", "frame_formats", "Model", "State", "Controls", "Solver",
    "StepReport", "ObjectRange", "SceneDesc", "TautError", "InputError", "SimulationError", "__version__",
]


def _json_data(value, where, path):
    """``value`` as plain JSON data (numpy arrays and scalars, tuples become lists and numbers).
    InputError at ``where:path`` (parse_scene's path notation) for what JSON cannot hold."""
    def at():
        return where + ":" + path if path else where

    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        if not _math.isfinite(value):
            raise InputError(at(), "must be finite (JSON has no NaN or Inf)")
        return value
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise InputError(at(), "keys must be strings, got %r" % (k,))
            out[k] = _json_data(v, where, path + "." + k if path else k)
        return out
    if isinstance(value, (list, tuple)):
        return [_json_data(v, where, "%s[%d]" % (path, i)) for i, v in enumerate(value)]
    tolist = getattr(value, "tolist", None)  # numpy arrays and scalars
    if tolist is not None:
        return _json_data(tolist(), where, path)
    raise InputError(at(), "%s is not JSON data" % type(value).__name__)


class Scene:
    """A scene as editable Python data: ``data`` is the scene file's JSON (dicts, lists,
    numbers, strings; numpy arrays are accepted too), ``where`` names it in errors (the file, or
    ``builtin:<name>``) and ``base_dir`` is where its relative mesh paths start.

    Nothing is copied out of ``data`` until it is used: build_model, make_solver, run, compare
    and validate() serialise it and run taut's scene parser on it, so an edit is validated
    exactly like a file (defaults filled, units SI) and errors name the JSON path, e.g.
    ``InputError('builtin:rope:objects[0].material.young', 'must be > 0')``.
    """

    def __init__(self, data, where="<python>", base_dir="."):
        self.data = data
        self.where = where
        self.base_dir = base_dir

    def to_json(self, indent=None):
        """The scene as JSON text (InputError for data JSON cannot hold, e.g. NaN)."""
        return _json.dumps(_json_data(self.data, self.where, ""), indent=indent)

    def validate(self):
        """Parses and validates the data now; returns the SceneDesc (read-only, defaults filled)
        or raises InputError naming the JSON path."""
        return _taut.parse_scene(self.to_json(), self.where, self.base_dir)

    def override(self, *assignments):
        """Applies ``PATH=VALUE`` overrides (the command line's ``--set``: dot-separated PATH,
        numbers index arrays, VALUE read as JSON else as a string) to ``data``; returns self."""
        text = _taut.override_scene_json(self.to_json(), self.where, list(assignments))
        self.data = _json.loads(text)
        return self

    def copy(self):
        """A deep copy of the data, with the same where and base_dir."""
        return Scene(_json.loads(self.to_json()), self.where, self.base_dir)

    @property
    def name(self):
        """The validated scene name."""
        return self.validate().name

    @property
    def dt(self):
        """The validated frame time step, s."""
        return self.validate().dt

    @property
    def frames(self):
        """The validated frame count."""
        return self.validate().frames

    @property
    def solver(self):
        """The validated solver settings (name, scheme, iterations, substeps, relaxation, tolerance)."""
        return self.validate().solver

    def __repr__(self):
        return "<taut.Scene from %s>" % self.where


def _scene(scene):
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, (str, _os.PathLike)):
        return load_scene(_os.fspath(scene))
    raise TypeError("expected a taut.Scene or a scene file / built-in name, got %s" % type(scene).__name__)


def load_scene(name_or_path, overrides=()):
    """Loads a built-in scene by name (``taut.builtin_scenes()``) or a .json file, applies
    ``overrides`` (``PATH=VALUE`` strings, as ``taut run --set``) and validates it. Returns a
    Scene whose ``data`` is the JSON with the overrides applied. Raises InputError (a missing
    file, invalid JSON at ``file:line:column``, a bad key at ``file:json.path``, a bad override
    at ``--set PATH``)."""
    text, where, base_dir = _taut.read_scene_source(_os.fspath(name_or_path))
    overrides = list(overrides)
    if overrides:
        text = _taut.override_scene_json(text, where, overrides)
    _taut.parse_scene(text, where, base_dir)  # validate now: errors name the file and JSON path
    return Scene(_json.loads(text), where, base_dir)


def builtin_scenes():
    """The built-in scenes as a dict name -> description."""
    return dict(_taut.builtin_scenes())


def build_model(scene):
    """Builds the immutable Model of a scene (a Scene, or a file / built-in name): particles,
    masses, constraint batches, colliders. InputError for what shows only after meshing."""
    return _taut.build_model(_scene(scene).validate())


def make_solver(scene, model):
    """Creates the scene's solver (``solver.name``, ``scheme``, ... of the scene) for ``model``.
    Its step() defaults to the scene's dt, substeps and iterations. InputError naming
    ``solver.name`` when the solver cannot take the model."""
    return _taut.make_solver(_scene(scene).validate(), model)


def run(scene, out=None, formats=("obj",), threads=0, positions=False, stats=None):
    """Runs a whole scene as ``taut run`` does (the same loop, so the same bits): frames
    0..frames, diagnostics per frame, and with ``out`` the frame files (``formats``) and
    render.json in that folder; ``stats`` writes the statistics JSON there (also when the
    simulation fails, as ``taut run --stats``).

    Returns a dict: per-frame numpy arrays indexed by frame 0..N (``frame``, ``time``,
    ``wall_ms``, ``kinetic_energy``, ``potential_energy``, ``elastic_energy``,
    ``max_violation``, ``residual``, ``constraint_residual``, ``mean_edge_strain``, ``contacts``, and (N+1, 3)
    ``center_of_mass``, ``bbox_min``, ``bbox_max``), with ``positions`` an (N+1, n, 3) array of
    every frame's positions when asked; and ``scene``, ``solver``, ``residual_name``,
    ``particles``, ``frames``, ``total_wall_s``, ``simulate_wall_s``, ``constraint_counts``,
    ``color_counts``. Raises InputError (bad scene, unknown format, an output folder that cannot
    be made) or SimulationError (where: the scene; earlier frames are written)."""
    s = _scene(scene)
    return _taut.run(s.validate(), "" if out is None else _os.fspath(out), list(formats), threads, positions,
                     "" if stats is None else _os.fspath(stats))


def compare(scene, solvers=None, reference="newton", frames=10, iterations=(1, 2, 5, 10, 20, 50, 100), threads=0,
            out=None):
    """``taut compare``: every solver (``solvers``: names, ``"all"``, ``"-NAME"`` to leave one
    out; None: all that take the scene) measured against ``reference`` step by step from the
    reference's own states, at each iteration budget (docs/solvers.md). Substeps are forced to 1
    (noted in ``notes``). With ``out`` the CSV files, plots.gp and the plots are written there
    as ``taut compare --out``.

    Returns a dict: ``rows`` (per solver, budget and frame: ``solver`` list and numpy arrays
    ``iterations``, ``frame``, ``wall_ms``, ``rel_error``, ``grad_norm``, ``G``,
    ``max_violation``; NaN where compare.csv leaves the field empty), ``summary`` (medians per
    solver and budget), ``reference_frames``, ``reference_positions`` ((N+1, n, 3)),
    ``solvers``, ``iterations``, ``reference``, ``energy``, ``energy_reason``, ``notes``,
    ``warnings`` (and ``plot_warning`` with ``out``)."""
    s = _scene(scene)
    return _taut.compare(s.validate(), [] if solvers is None else [solvers] if isinstance(solvers, str) else list(solvers),
                         reference, frames, list(iterations), threads, "" if out is None else _os.fspath(out))


from ._sweep import sweep  # noqa: E402  (after the names it uses)
