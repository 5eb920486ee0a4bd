"""phalanx: leader-follower formation control of non-holonomic mobile robots.

The maths core (pure, vectorized functions on float64 arrays shaped (..., N)):

* :mod:`phalanx.kinematics` -- unicycle model, eq. (1)
* :mod:`phalanx.saturation` -- curvature-preserving saturation, eq. (3)
* :mod:`phalanx.references` -- the virtual leader's trajectory
* :mod:`phalanx.virtual` -- virtual robots, eqs. (4)-(8)
* :mod:`phalanx.control` -- tracking error, law and Lyapunov function, eqs. (9)-(16)

and around it :mod:`phalanx.scenarios` (TOML files), :mod:`phalanx.simulation`,
:mod:`phalanx.results` and :mod:`phalanx.plots`.  SI units and radians throughout.
"""

from .results import FIELDS, Result, read_trajectory_csv
from .scenarios import Scenario, ScenarioError, load_scenario, parse_scenario
from .simulation import simulate, simulate_batch

__version__ = "0.1.0"

__all__ = [
    "FIELDS",
    "Result",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "parse_scenario",
    "read_trajectory_csv",
    "simulate",
    "simulate_batch",
    "__version__",
]
