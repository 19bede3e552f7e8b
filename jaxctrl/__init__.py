"""jaxctrl: a JAX-native, differentiable, vectorised simulator and gain tuner for robot
manipulator control, after the thesis "Neural network based non-linear control methods with
observer design for robotic manipulators".

Importing jaxctrl enables float64 (see `jaxctrl._config`).
"""

from . import _config  # noqa: F401  (enables x64 before anything is traced)
from . import controllers as controllers
from . import disturbances as disturbances
from . import fast_paths as fast_paths
from . import metrics as metrics
from . import plants as plants
from . import references as references
from . import scenarios as scenarios
from . import step_size as step_size
from .fast_paths import compiler_options as compiler_options
from .friction import Friction as Friction
from .scenarios import Scenario as Scenario
from .simulate import Trajectory as Trajectory
from .simulate import simulate as simulate

from ._version import __version__ as __version__  # noqa: E402
from . import tune as tune  # noqa: E402  (after simulate, which it uses)
from . import networks as networks  # noqa: E402
from . import schedule as schedule  # noqa: E402  (after tune, which it uses)
from . import stats as stats  # noqa: E402
