# Type stub of the taut package (python/taut/__init__.py and the compiled taut._taut).
import os
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int32]
SceneLike = Union["Scene", str, os.PathLike]

class TautError(Exception):
    where: str
    message: str
    def __init__(self, where: str, message: str) -> None: ...

class InputError(TautError, ValueError): ...
class SimulationError(TautError, RuntimeError): ...

class SceneDesc:
    name: str
    source: str
    dt: float
    frames: int
    damping: float
    gravity: FloatArray
    solver: Dict[str, Any]
    objects: List[str]

class Scene:
    data: Any
    where: str
    base_dir: str
    def __init__(self, data: Any, where: str = ..., base_dir: str = ...) -> None: ...
    def to_json(self, indent: Optional[int] = ...) -> str: ...
    def validate(self) -> SceneDesc: ...
    def override(self, *assignments: str) -> "Scene": ...
    def copy(self) -> "Scene": ...
    @property
    def name(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def frames(self) -> int: ...
    @property
    def solver(self) -> Dict[str, Any]: ...

class ObjectRange:
    name: str
    type: str
    first_particle: int
    particle_count: int
    particles: slice
    triangles: IndexArray
    polyline: IndexArray
    tetrahedra: IndexArray

class Model:
    scene_name: str
    particle_count: int
    rest_position: FloatArray
    initial_velocity: FloatArray
    mass: FloatArray
    inverse_mass: FloatArray
    kinematic: IndexArray
    pin_particle: IndexArray
    pin_compliance: FloatArray
    objects: List[ObjectRange]
    gravity: FloatArray
    damping: float
    colliders: int
    constraint_counts: Dict[str, int]
    def object(self, name: str) -> ObjectRange: ...
    def __len__(self) -> int: ...

class Controls:
    kinematic_target: FloatArray
    pin_target: FloatArray
    external_force: Optional[FloatArray]

class State:
    position: FloatArray
    velocity: FloatArray
    time: float
    frame: int
    @property
    def controls(self) -> Controls: ...
    particle_count: int
    def copy(self) -> "State": ...
    def __len__(self) -> int: ...

class StepReport:
    status: str
    ok: bool
    bad_particle: int
    warnings: int
    warning_names: List[str]
    contacts: int
    iterations: int
    primal_residual: float
    constraint_residual: float

class Solver:
    name: str
    residual_name: str
    dt: float
    substeps: int
    iterations: int
    def step(self, model: Model, state: State, *, dt: Optional[float] = ..., substeps: Optional[int] = ...,
             iterations: Optional[int] = ..., threads: int = ..., check: bool = ...) -> StepReport: ...
    def residuals(self, model: Model, state: State, report: StepReport) -> None: ...

def load_scene(name_or_path: Union[str, os.PathLike], overrides: Iterable[str] = ...) -> Scene: ...
def builtin_scenes() -> Dict[str, str]: ...
def build_model(scene: SceneLike) -> Model: ...
def make_solver(scene: SceneLike, model: Model) -> Solver: ...
def initial_state(model: Model) -> State: ...
def diagnostics(model: Model, state: State, report: Optional[StepReport] = ...) -> Dict[str, Any]: ...
def solver_list() -> List[Tuple[str, str]]: ...
def scheme_list() -> List[str]: ...
def frame_formats() -> List[str]: ...
def run(scene: SceneLike, out: Optional[Union[str, os.PathLike]] = ..., formats: Sequence[str] = ...,
        threads: int = ..., positions: bool = ..., stats: Optional[Union[str, os.PathLike]] = ...) -> Dict[str, Any]: ...
def compare(scene: SceneLike, solvers: Optional[Union[str, Sequence[str]]] = ..., reference: str = ...,
            frames: int = ..., iterations: Sequence[int] = ..., threads: int = ...,
            out: Optional[Union[str, os.PathLike]] = ...) -> Dict[str, Any]: ...
def sweep(scene: SceneLike, params: Union[Dict[str, Sequence[Any]], Sequence[str]], out: Union[str, os.PathLike],
          zip: bool = ..., frames: Optional[int] = ..., scheduler: Optional[Any] = ..., workers: Optional[int] = ...,
          threads: int = ..., formats: Sequence[str] = ..., retries: int = ..., progress: Optional[bool] = ...,
          on_row: Optional[Any] = ...) -> List[Dict[str, Any]]: ...
