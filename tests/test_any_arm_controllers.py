"""Every registered controller on an arm from its URDF: the model-based laws, with their default
gains sized to the arm, track a 4-joint arm from an off-reference start; the learned-scheduling
laws refuse an arm their shipped schedules were not trained on until given models."""

import numpy as np
import pytest

import jaxctrl
from jaxctrl import controllers, plants, scenarios

from conftest import representative

pytest.importorskip("yourdfpy")

_SCHEDULED = ("absmc", "nn_apidsmcb", "anfis_apidsmcb")
_MODEL_BASED = [n for n in controllers.names() if n != "zero" and n not in _SCHEDULED]
# one law of each kind in the default suite (computed torque, PID surface, integral terminal,
# NN, NN + observer); the others with `pytest -m slow` (each a ~5 s compilation)
_DEFAULT_SUITE = ("pd", "pidsmcb", "ibtsmc", "nnbsmc", "nnaoibtsmc")
_OFFSET = 0.05  # rad, the start's distance from the reference on every joint


@pytest.fixture(scope="module")
def four_joint_scenario():
    """The Panda's first four joints (`tip="panda_link4"`), an arm of a joint count no thesis
    plant has: no disturbance, started 0.05 rad off the reference, the torque unsaturated (the
    defaults are sized to reject joint_tracking's 10 % step, so their answer to an offset start
    is ~3x the effort limits: this checks the laws' convergence, not the actuators')."""
    arm = plants.robot("panda", tip="panda_link4")
    base = scenarios.make("joint_tracking", plant=arm)
    return scenarios.make("joint_tracking", plant=arm, t1=1.0, disturbance=None,
                          torque_limit=None, q0=np.asarray(base.q0) + _OFFSET)


@pytest.mark.parametrize("name", representative(_MODEL_BASED, _DEFAULT_SUITE))
def test_every_model_based_controller_tracks_a_four_joint_urdf_arm(four_joint_scenario, name):
    scn = four_joint_scenario
    assert scn.n_dof == 4
    traj = jaxctrl.simulate(scn, controllers.make(name, scn.plant), save_every=10)
    assert int(traj.status) == 0
    error = np.abs(np.asarray(traj.error))
    assert error[0].max() == pytest.approx(_OFFSET, rel=1e-9)
    # from 0.05 rad to below 1e-4 rad on every joint over the last 0.2 s for the laws with
    # sized surfaces (measured: 4e-10 for PD, 2e-9 for SMCB, 2.4e-6 for IBTSMC), below 2e-2 for
    # the neural ones on the generic surfaces (1.3e-2 for NNTSMC, its network still adapting)
    bound = 2e-2 if name.startswith("nn") else 1e-4
    assert error[-20:].max() < bound, error[-20:].max(axis=0)


@pytest.mark.parametrize("name", _SCHEDULED)
def test_scheduled_controllers_ask_for_models_on_a_urdf_arm(name):
    arm = plants.robot("ur5")
    with pytest.raises(ValueError, match="option 'models' is required on plant 'ur5'"):
        controllers.make(name, arm)
    # the thesis's own plants keep their shipped schedules (or the 2-DOF arm's)
    assert isinstance(controllers.make(name, plants.make("two_link_lab")), controllers.Scheduled)


def test_a_scheduled_controller_builds_on_a_urdf_arm_with_its_models():
    from jaxctrl.controllers._scheduled_catalogue import shipped_models

    arm = plants.robot("ur5")
    models = shipped_models("ch3", "mlp", ("K_w", "phi"))[0]  # stand-in models: they build
    ctrl = controllers.make("nn_apidsmcb", arm, models=models)
    assert isinstance(ctrl, controllers.Scheduled)
