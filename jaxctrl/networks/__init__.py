"""Function approximators of the adaptive and scheduled controllers.

- `RBFLayer`: the Gaussian RBF layer of the NN sliding-mode laws and the observer (4.1)-(4.2).
- `MEMBERSHIP_FUNCTIONS`: MATLAB's eight membership functions (`gaussmf`, `gauss2mf`, ...).
- `ANFIS`, `fit_anfis`: first-order Sugeno ANFIS with Jang's hybrid learning (§2.6, §3.3.2).
- `MLP`, `fit_mlp`: the two-layer `fitnet` network trained by Levenberg-Marquardt (§3.3.1).
"""

from .anfis import ANFIS as ANFIS
from .anfis import ANFISHistory as ANFISHistory
from .anfis import fit_anfis as fit_anfis
from .membership import MEMBERSHIP_FUNCTIONS as MEMBERSHIP_FUNCTIONS
from .membership import N_PARAMS as N_PARAMS
from .mlp import MLP as MLP
from .mlp import MLPHistory as MLPHistory
from .mlp import fit_mlp as fit_mlp
from .rbf import RBFLayer as RBFLayer
from .rbf import check_initial_weights as check_initial_weights
from .rbf import initial_weights as initial_weights
from .serialise import ExpOutput as ExpOutput
from .serialise import load_model as load_model
from .serialise import save_model as save_model
