"""Robot models (plants): how commanded (v, omega) become motion.  One file per model.

Every model is a frozen dataclass with vectorized methods over arrays shaped (..., N):

* ``init(x, y, theta) -> state`` -- a dict of arrays (pose, plus any actuator state);
* ``step(state, v_cmd, omega_cmd, dt, stuck=None) -> state`` -- advance by dt with the
  commands held; ``stuck`` (bool array) marks robots that cannot move (blocked or failed:
  their velocities are zero);
* ``pose(state) -> (x, y, theta)`` and ``velocity(state) -> (v, omega)`` -- what sensors see.

Register a model by name in :data:`MODELS` so that scenario files can choose it
(``[model] type = "..."``).
"""

from .diffdrive import PRESETS, DiffDrive
from .lagged import LaggedUnicycle
from .unicycle import Unicycle

MODELS = {"unicycle": Unicycle, "lagged": LaggedUnicycle, "diffdrive": DiffDrive}


def model_class(name: str):
    """The model class registered as ``name`` ("mujoco" is loaded on demand)."""
    if name == "mujoco":
        from .mujoco import MujocoDiffDrive  # imports mujoco itself only when stepped

        return MujocoDiffDrive
    return MODELS[name]


__all__ = ["MODELS", "PRESETS", "DiffDrive", "LaggedUnicycle", "Unicycle", "model_class"]
