"""The registered controllers: gains, printed gains and builders (see each class's docstring).

Printed (thesis) gains by plant (the plant the thesis tuned the controller on), `gains="thesis"`;
where they do not track on their scenario the default is jaxctrl's own tuning
(`data/tuned_gains.json`, `_tuned.py`):
- pd: Table 2.7.1 (single link, ISTE column: Kp = 0.015, Kd = 15.82).
- pid: Table 2.7.2 (single link, ISTE), Table 3.4.2 (two_link), Table 3.5.1 (three_link_planar),
  ISTE, 10 % disturbance.
- smc: §4.5 on the OTDIRM (K_w = 931.51, lambda = 156, phi = 0.1); Tables 3.4.3 / 3.5.2 (10 %) on
  the 2- and 3-DOF arms (K_w = 315.7, lambda = 9.25, phi = 1: the tanh(s) of (2.23)).
- smcb: Tables 3.4.4 / 3.5.3 (10 %): K_w = 589.03, lambda = 870.44, phi = 0.0842.
- pidsmcb: Tables 3.4.5 / 3.5.4 (10 %).
- bsmc: §4.8.1 on the OTDIRM (lambda1 = 60, K_w = 540, phi = 0.004); §4.8.2 on the lab arm
  (6.5042, 1, 0.322); Table 2.7.4 (10 %) on the single link (4.32, 257.25, 0.033).
- ibsmc: §4.12 (lambda1 = 100, lambda2 = 20, K_w = 970, phi = 0.004).
- tsmc: §5.5 (lambda = 200, Omega1/Omega2 = 5/3, K_w = 440, phi = 0.1).
- btsmc: §5.9 (lambda1 = 980, lambda2 = 100, 5/3, K_w = 440, phi = 0.1).
- ibtsmc: §5.13 (lambda1 = 980, lambda2 = 100, lambda3 = 540, 5/3, K_w = 440, phi = 0.01).
Elsewhere the generic defaults below; they stabilise every registered plant without disturbance
(tested on every scenario).
"""

from __future__ import annotations

from ..networks import RBFLayer
from .neural import NeuralSlidingModeController
from .observer import NNAO, Observed
from .pid import PD, PID, Zero
from ._registry import ControllerSpec
from ._sized import INTEGRAL, PD_GAINS, PID_GAINS, SLOPE, TERMINAL_SLOPE
from .smc import SlidingModeController
from .surfaces import (BacksteppingSurface, BacksteppingTerminalSurface,
                       IntegralBacksteppingSurface, LinearSurface, PIDSurface, TerminalSurface)
from .switching import SWITCHING

_OTDIRM = ("otdirm", "otdirm_published")
_SINGLE = ("single_link_rigid", "single_link_flexible")


def _for(plants, gains):
    return {p: dict(gains) for p in plants}


def _terminal_ratio(owner, gains):
    import numpy as np

    from .._validation import is_concrete

    if is_concrete(gains["omega1"]):
        a = np.asarray(gains["omega1"]) / np.asarray(gains["omega2"])
        if not np.all((a > 1) & (a < 2)):
            raise ValueError(f"controller {owner!r}: gains 'omega1'/'omega2' must satisfy "
                             f"1 < omega1/omega2 < 2 (the terminal surfaces' range), got {a.tolist()}")


def _smc_builder(surface_fn, owner):
    def build(model, g, o):
        surface = surface_fn(g, o)
        return SlidingModeController(model=model, surface=surface, K_w=g["K_w"], phi=g["phi"],
                                     switching=o["switching"])
    return build


def _terminal(g, o):
    _terminal_ratio("tsmc", g)
    return TerminalSurface(lam=g["lam"], omega1=g["omega1"], omega2=g["omega2"], form=o["surface"])


def _btsmc(g, o):
    _terminal_ratio("btsmc", g)
    return BacksteppingTerminalSurface(lam1=g["lam1"], lam2=g["lam2"], omega1=g["omega1"],
                                       omega2=g["omega2"], pinv_eps=o["pinv_eps"],
                                       joint_wise=o["joint_wise"])


def _ibtsmc(g, o):
    _terminal_ratio("ibtsmc", g)
    return BacksteppingTerminalSurface(lam1=g["lam1"], lam2=g["lam2"], lam3=g["lam3"],
                                       omega1=g["omega1"], omega2=g["omega2"],
                                       pinv_eps=o["pinv_eps"], joint_wise=o["joint_wise"])


_SW = dict(switching="tanh")
_SW_CHOICE = dict(switching=SWITCHING)
# pinv_eps = 1e-2: with 1e-6 the (1/s^T) term spikes at every zero crossing of s (IBTSMC on
# otdirm_ch4: TV 2e7 vs 2e3 over 3 s, same tracking error); the regularised term is bounded by
# |c| / (2 sqrt(eps)).
_PINV = dict(pinv_eps=1e-2, joint_wise=False)
_TERMINAL = dict(omega1=5.0, omega2=3.0)

CATALOGUE: dict[str, ControllerSpec] = {
    "zero": ControllerSpec(gains=(), build=lambda m, g, o: Zero(model=m), generic={}),
    "pd": ControllerSpec(
        gains=("Kp", "Kd"), generic=dict(Kp=100.0, Kd=20.0),
        thesis=_for(_SINGLE, dict(Kp=0.015, Kd=15.82)),
        options=dict(disturbance_feedforward=None), sized_rates=PD_GAINS,
        build=lambda m, g, o: PD(model=m, disturbance_feedforward=o["disturbance_feedforward"], **g)),
    "pid": ControllerSpec(
        gains=("Kp", "Ki", "Kd"), generic=dict(Kp=300.0, Ki=1000.0, Kd=30.0),
        thesis={**_for(_SINGLE, dict(Kp=0.634, Ki=0.434, Kd=16.3)),
                "two_link": dict(Kp=[814.9, 380.2], Ki=[631.5, 427.6], Kd=[745.1, 169.7]),
                "three_link_planar": dict(Kp=[627.3, 380.2, 516.2], Ki=[631.5, 427.6, 520.4],
                                          Kd=[745.1, 169.7, 871.2])},
        options=dict(disturbance_feedforward=None), nonnegative=("Ki",), sized_rates=PID_GAINS,
        build=lambda m, g, o: PID(model=m, disturbance_feedforward=o["disturbance_feedforward"], **g)),
    "smc": ControllerSpec(
        gains=("lam", "K_w", "phi"), generic=dict(lam=10.0, K_w=50.0, phi=0.1),
        thesis={**_for(_OTDIRM, dict(lam=156.0, K_w=931.51, phi=0.1)),
                **_for(("two_link", "three_link_planar"), dict(lam=9.25, K_w=315.7, phi=1.0))},
        options=_SW, choices=_SW_CHOICE, sized_rates=dict(lam=SLOPE),
        build=_smc_builder(lambda g, o: LinearSurface(lam=g["lam"]), "smc")),
    "smcb": ControllerSpec(
        gains=("lam", "K_w", "phi"), generic=dict(lam=10.0, K_w=50.0, phi=0.05),
        thesis=_for(("two_link", "three_link_planar"), dict(lam=870.44, K_w=589.03, phi=0.0842)),
        options=_SW, choices=_SW_CHOICE, sized_rates=dict(lam=SLOPE),
        build=_smc_builder(lambda g, o: LinearSurface(lam=g["lam"]), "smcb")),
    "bsmc": ControllerSpec(
        gains=("lam1", "K_w", "phi"), generic=dict(lam1=10.0, K_w=50.0, phi=0.05),
        thesis={**_for(_OTDIRM, dict(lam1=60.0, K_w=540.0, phi=0.004)),
                "two_link_lab": dict(lam1=6.5042, K_w=1.0, phi=0.322),
                **_for(_SINGLE, dict(lam1=4.32, K_w=257.25, phi=0.033))},
        options=_SW, choices=_SW_CHOICE, sized_rates=dict(lam1=SLOPE),
        build=_smc_builder(lambda g, o: BacksteppingSurface(lam1=g["lam1"]), "bsmc")),
    "pidsmcb": ControllerSpec(
        gains=("Kp", "Ki", "Kd", "K_w", "phi"),
        generic=dict(Kp=100.0, Ki=100.0, Kd=10.0, K_w=50.0, phi=0.5),
        thesis={"two_link": dict(Kp=[734.5, 747.2], Ki=[780.2, 786.4], Kd=[461.3, 106.1],
                                 K_w=992.9, phi=0.1709),
                "three_link_planar": dict(Kp=[734.5, 747.2, 814.9], Ki=[780.2, 786.4, 631.5],
                                          Kd=[461.3, 106.1, 745.1], K_w=992.9, phi=0.1709)},
        options=_SW, choices=_SW_CHOICE, nonnegative=("Ki",),
        sized_rates=dict(Kp=SLOPE, Ki=INTEGRAL),  # in units of K_d
        build=_smc_builder(lambda g, o: PIDSurface(Kp=g["Kp"], Ki=g["Ki"], Kd=g["Kd"]), "pidsmcb")),
    "ibsmc": ControllerSpec(
        gains=("lam1", "lam2", "K_w", "phi"), generic=dict(lam1=10.0, lam2=5.0, K_w=50.0, phi=0.05),
        thesis=_for(_OTDIRM, dict(lam1=100.0, lam2=20.0, K_w=970.0, phi=0.004)),
        options={**_SW, **_PINV}, choices=_SW_CHOICE, sized_rates=dict(lam1=SLOPE, lam2=INTEGRAL),
        build=_smc_builder(lambda g, o: IntegralBacksteppingSurface(
            lam1=g["lam1"], lam2=g["lam2"], pinv_eps=o["pinv_eps"], joint_wise=o["joint_wise"]),
            "ibsmc")),
    "tsmc": ControllerSpec(
        gains=("lam", "omega1", "omega2", "K_w", "phi"),
        generic=dict(lam=10.0, **_TERMINAL, K_w=50.0, phi=0.1),
        thesis=_for(_OTDIRM, dict(lam=200.0, **_TERMINAL, K_w=440.0, phi=0.1)),
        options={**_SW, "surface": "nonsingular"}, error_layer="lam",
        sized_rates=dict(lam=TERMINAL_SLOPE),
        choices={**_SW_CHOICE, "surface": ("nonsingular", "printed")},
        build=_smc_builder(_terminal, "tsmc")),
    "btsmc": ControllerSpec(
        gains=("lam1", "lam2", "omega1", "omega2", "K_w", "phi"),
        generic=dict(lam1=10.0, lam2=10.0, **_TERMINAL, K_w=50.0, phi=0.1),
        thesis=_for(_OTDIRM, dict(lam1=980.0, lam2=100.0, **_TERMINAL, K_w=440.0, phi=0.1)),
        options={**_SW, **_PINV}, choices=_SW_CHOICE, sized_rates=dict(lam1=SLOPE),
        build=_smc_builder(_btsmc, "btsmc")),
    "ibtsmc": ControllerSpec(
        gains=("lam1", "lam2", "lam3", "omega1", "omega2", "K_w", "phi"),
        generic=dict(lam1=10.0, lam2=10.0, lam3=5.0, **_TERMINAL, K_w=50.0, phi=0.1),
        thesis=_for(_OTDIRM, dict(lam1=980.0, lam2=100.0, lam3=540.0, **_TERMINAL, K_w=440.0,
                                  phi=0.01)),
        options={**_SW, **_PINV}, choices=_SW_CHOICE, sized_rates=dict(lam1=SLOPE, lam3=INTEGRAL),
        build=_smc_builder(_ibtsmc, "ibtsmc")),
}


# --- RBF neural-network variants (Ch 4-5) and their observer-based forms ----------------------
# The surface gains, K_w and phi are the model-based controller's (the thesis reuses them);
# k1 = 10 (> 2, Theorem 4.3.1), B = 50, 7 RBF neurons, chosen here (reading 7).
_NN = dict(k1=10.0, B=50.0)
# generic plants: k1 = 2.5 (still > 2): k1 = 10 on the lab arm's D ~ 5e-3 kg m^2 is a 2000 /s
# loop that RK4 at 1e-3 s cannot resolve.
_NN_GENERIC = dict(k1=2.5, B=50.0)
# Observer (NNAO): Lambda1 = Lambda3 = 200 (Lambda2 = 4e4), B_o = 100, filter omega_f = 2000 rad/s:
# with 20/20 the OTDIRM's joint-1 friction (20 qd1 on D11 ~ 0.1) leaves p_tilde ~ 2 rad/s.
_NNAO = dict(Lambda1=200.0, Lambda3=200.0, B_o=100.0, omega_f=2000.0)
_NN_OPTIONS = dict(switching="tanh", include_tau0=False, adapt=True, neurons=7)
# phi_twice=False: the printed s_hat = s / phi then tanh(s_hat / phi) (4.40), (4.43) gives a loop
# gain ~ K_w / phi^2 (6e4 per s with BSMC's phi = 0.004) that the 1e-4 s grid cannot resolve
# (the rollout diverges); `phi_twice=True` selects the printed form (reading 4).
# law_form="printed": (4.43) and its twins, tau = Lambda3 s_hat + K tanh(s_hat / phi) + W^T sigma(X_hat)
# with s_hat = s / phi and X_hat from p_hat (4.41); the default is the NN law of the full-state
# variant fed q_hat, q_hat_dot (k1 s, s divided by phi once, X_hat from q_hat_dot (4.23)).
_NNAO_OPTIONS = dict(_NN_OPTIONS, observer_form="realisable", phi_twice=False, observer_neurons=7,
                     law_form="jaxctrl")

_SURFACES = {
    "smc": (lambda g, o: LinearSurface(lam=g["lam"]), ("lam",)),
    "bsmc": (lambda g, o: BacksteppingSurface(lam1=g["lam1"]), ("lam1",)),
    "ibsmc": (lambda g, o: IntegralBacksteppingSurface(lam1=g["lam1"], lam2=g["lam2"]), ("lam1", "lam2")),
    "tsmc": (lambda g, o: TerminalSurface(lam=g["lam"], omega1=g["omega1"], omega2=g["omega2"],
                                          form=o.get("surface", "nonsingular")),
             ("lam", "omega1", "omega2")),
    "btsmc": (_btsmc, ("lam1", "lam2", "omega1", "omega2")),
    "ibtsmc": (_ibtsmc, ("lam1", "lam2", "lam3", "omega1", "omega2")),
}


def _neural_law(model, surface, g, o, phi_twice, printed=False):
    n = model.n_dof
    return NeuralSlidingModeController(
        model=model, surface=surface, network=RBFLayer.diagonal_grid(5 * n, m=o["neurons"]),
        K_w=g["K_w"], phi=g["phi"], k1=g["Lambda3"] if printed else g["k1"], B=g["B"],
        switching=o["switching"], include_tau0=o["include_tau0"], adapt=o["adapt"],
        phi_twice=phi_twice or printed, network_velocity="p_hat" if printed else "qd")


def _neural_builder(base):
    surface_fn, _ = _SURFACES[base]

    def build(model, g, o):
        if base.endswith("tsmc"):
            _terminal_ratio("nn" + base, g)
        return _neural_law(model, surface_fn(g, {**_PINV, **o}), g, o, phi_twice=False)
    return build


def _observer_builder(base):
    surface_fn, _ = _SURFACES[base]

    def build(model, g, o):
        if base.endswith("tsmc"):
            _terminal_ratio("nnao" + base, g)
        law = _neural_law(model, surface_fn(g, {**_PINV, **o}), g, o, phi_twice=o["phi_twice"],
                          printed=o["law_form"] == "printed")
        n = model.n_dof
        observer = NNAO(model=model, network=RBFLayer.diagonal_grid(2 * n, m=o["observer_neurons"]),
                        Lambda1=g["Lambda1"], Lambda3=g["Lambda3"], B_o=g["B_o"],
                        omega_f=g["omega_f"], form=o["observer_form"], adapt=o["adapt"])
        return Observed.compose(law, observer)
    return build


def _variant_specs():
    specs = {}
    for base, (_, surface_gains) in _SURFACES.items():
        model_spec = CATALOGUE[base]
        law_gains = (*surface_gains, "K_w", "phi")
        def pick(gains, extra):
            return {k: gains[k] for k in law_gains} | extra
        generic = pick(model_spec.generic, _NN_GENERIC)
        thesis = {plant: pick(gains, _NN if plant in _OTDIRM else _NN_GENERIC)
                  for plant, gains in model_spec.thesis.items()}
        nn_options = dict(_NN_OPTIONS, **({"surface": "nonsingular"} if base == "tsmc" else {}))
        choices = dict(_SW_CHOICE, **({"surface": ("nonsingular", "printed")} if base == "tsmc" else {}))
        specs["nn" + base] = ControllerSpec(
            gains=(*law_gains, "k1", "B"), generic=generic, thesis=thesis,
            options=nn_options, choices=choices, build=_neural_builder(base),
            layer_per_step=False)
        specs["nnao" + base] = ControllerSpec(
            gains=(*law_gains, "k1", "B", *_NNAO), generic=generic | _NNAO,
            thesis={plant: gains | _NNAO for plant, gains in thesis.items()},
            options=dict(_NNAO_OPTIONS, **({"surface": "nonsingular"} if base == "tsmc" else {})),
            choices=dict(choices, observer_form=("realisable", "printed"),
                         law_form=("jaxctrl", "printed")),
            build=_observer_builder(base), layer_per_step=False)
    return specs


CATALOGUE.update(_variant_specs())


# --- learned gain scheduling (Ch 2-3): ANFIS- and MLP-scheduled BSMC / PIDSMCB --------------
from ._scheduled_catalogue import scheduled_specs  # noqa: E402  (needs the bases above)

CATALOGUE.update(scheduled_specs(CATALOGUE))


# --- gains jaxctrl tuned where the printed ones do not track (data/tuned_gains.json) ---------
def _with_tuned_gains():
    import dataclasses

    from . import _tuned

    for name, spec in CATALOGUE.items():
        tuned = _tuned.gains_by_plant(name)
        if tuned:
            CATALOGUE[name] = dataclasses.replace(spec, tuned=tuned)


_with_tuned_gains()
