"""Gain tuning: objectives (2.5) and tuners side by side under one ask/tell interface.

    >>> scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.0)
    >>> obj = jaxctrl.tune.objective(scn, "pid", params=["Kp", "Kd"], cost="iste")
    >>> res = jaxctrl.tune.run(jaxctrl.tune.PSO(n_particles=16), obj, jax.random.key(0), 10)
    >>> res.best_params                                              # doctest: +SKIP
    {'Kp': ..., 'Kd': ...}

Any controller Module can be tuned, registered or your own, by name or by selector:

    >>> mine = MyController(model=scn.plant.nominal_model, kp=..., K=...)  # doctest: +SKIP
    >>> obj = jaxctrl.tune.objective(scn, mine, {"kp": lambda c: c.kp, "K": lambda c: c.K})
    >>> res = jaxctrl.tune.run(jaxctrl.tune.Gradient(), obj, jax.random.key(0), 50)  # doctest: +SKIP
    >>> res.best_params["K"]                                         # doctest: +SKIP

Tuners: `PSO` (2.6)-(2.7), `GA` (2.2.3, real or binary coded), `NelderMead` (fminsearch,
multi-start), `Gradient` (optax through the solver), `Evosax` (any evosax strategy).

Limits on the closed loop (`constraints`: peak torque, torque rate, settling error, any
margin) enter `objective(..., constraints=...)`; `run` re-runs every best point at dt/2 and
dt/10 (`step_check`).
"""

from ._base import AbstractTuner as AbstractTuner
from ._base import Box as Box
from .evosax_adapter import Evosax as Evosax
from .batch import evaluate as evaluate
from .batch import gradients as gradients
from .ga import GA as GA
from .gradient import Gradient as Gradient
from .nelder_mead import NelderMead as NelderMead
from .objective import COSTS as COSTS
from .function_objective import FunctionObjective as FunctionObjective
from .objective import Objective as Objective
from .objective import objective as objective
from .pso import PSO as PSO
from . import checkpoint as checkpoint
from .run import TuneResult as TuneResult
from .run import run as run
from .tracking import tracking as tracking
from . import constraints as constraints
from .step_check import step_check as step_check
from .pareto import Front as Front
from .pareto import pareto as pareto
from .pareto import non_dominated as non_dominated
from .objective import ALL_COSTS as ALL_COSTS
from .parallel import Repeats as Repeats
from .parallel import run_repeats as run_repeats

TUNERS = {"pso": PSO, "ga": GA, "nelder_mead": NelderMead, "gradient": Gradient}
