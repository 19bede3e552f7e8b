"""Closed-loop simulation: one pytree ODE (plant state, controller state) solved by diffrax.

    d/dt (x, c) = ( f_plant(t, x, tau + tau_d(t)),  g_controller(t, y(x), r(t), c) )
    tau = controller(t, y(x), r(t), c),   y(x) = (q, qd) measured,  r(t) = (q_d, qd_d, qdd_d)

Fixed-step solvers (RK4 by default; Euler, Heun, Midpoint, Ralston; "rk4_erk" is RK4 on
diffrax's stage loop) take steps of exactly `scenario.dt` with diffrax's solver step inside a
`lax.scan` (engine "scan"): no while-loop or step-size bookkeeping per step, a static trip
count, and reverse-mode gradients checkpointed at every saved sample (`jax.checkpoint` over
each block of `save_every` steps). Engine
"diffeqsolve" runs the same solver through `diffrax.diffeqsolve` with `ConstantStepSize` (the
same numbers; tested). Adaptive solvers (Tsit5, Dopri5, Dopri8, Bosh3) use `diffeqsolve` with a
PID step-size controller and save on the same grid.

The closed loop (`jaxctrl.closed_loop`) evaluates the plant's model terms once per evaluation
(`AbstractManipulator.at_state`: D(q), C(q, qd) qd, G(q), F(qd)) and hands them to the
controller wherever its nominal model is the plant itself. The CPU fast paths
(`jaxctrl.fast_paths`, one switch: `fast_paths=`) are the functions of
`jaxctrl.fast_paths.kernels` that plants and controllers call, made active for this rollout's
trace, and two explicit choices of the loop: unrolled Runge-Kutta stages, and for a rollout
the caller declares `batched=True` the state carried entry by entry.

A failed solve is a result, not an exception: `Trajectory.status` is 0 on success, 1 when the
state became non-finite or left the `divergence_bound` (|q| or |qd| > 1e6 by default), 2 when
the adaptive solver hit `max_steps` or failed otherwise.

Example:
    >>> scn = jaxctrl.scenarios.make("two_link_ch3", t1=2.0)
    >>> ctrl = jaxctrl.controllers.make("pid", scn.plant)
    >>> traj = jaxctrl.simulate(scn, ctrl)
    >>> traj.q.shape
    (2001, 2)
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from . import closed_loop
from . import fast_paths as _fast_paths
from ._compile import filter_jit
from ._custom_types import Array
from ._solvers import SOLVERS, is_adaptive, make_solver
from ._validation import check_choice, check_positive, is_concrete
from .fast_paths.entries import EntryLayout
from .controllers import AbstractController, Measurement
from .digital import Digital
from .saturation import Saturated
from .plants import AbstractManipulator
from .plants._base import mass_matrix_is_bad, mass_matrix_message, same_module
from .scenarios import Scenario
from .speed_limit import clipped_speed

STATUS_OK, STATUS_NONFINITE, STATUS_SOLVER_FAILED = 0, 1, 2


class Trajectory(eqx.Module):
    """A closed-loop rollout sampled every `save_every` steps.

    ts (T,); q, qd, q_ref, qd_ref, tau (control torque, disturbance excluded), tau_d (the
    disturbance) all (T, n); `outputs`: the controller's extra signals, each (T, ...);
    `controller_state`: its state pytree at the samples; `status`: 0 ok, 1 diverged
    (non-finite, or |q|, |qd| beyond `divergence_bound`), 2 solver failure; `stats`: the
    solver's accepted and rejected steps ("num_steps", "num_rejected_steps").
    """

    ts: Array
    q: Array
    qd: Array
    q_ref: Array
    qd_ref: Array
    tau: Array
    tau_d: Array
    outputs: dict
    controller_state: object
    status: Array
    # {"num_steps", "num_rejected_steps"}: the solver's accepted and rejected steps
    stats: dict = eqx.field(default_factory=dict)

    @property
    def error(self) -> Array:
        """Tracking error e = q_ref - q, (T, n)."""
        return self.q_ref - self.q

    @property
    def ok(self) -> Array:
        """True when the solve succeeded and stayed finite."""
        return self.status == STATUS_OK

    def to_pandas(self, flat: bool = False):
        """A pandas DataFrame indexed by time, a column per (signal, joint) (needs pandas;
        `jaxctrl.tabular.trajectory_frame`)."""
        from .tabular import trajectory_frame

        return trajectory_frame(self, flat=flat)


@dataclasses.dataclass(frozen=True)
class _Options:
    solver: object  # a name of `_solvers.SOLVERS` or a diffrax solver
    stepsize_controller: object  # None (the solver's default) or a diffrax controller
    engine: str
    save_every: int
    rtol: float
    atol: float
    max_steps: int
    divergence_bound: float
    progress: Optional[Callable[[float], None]]
    autodiff: str = "reverse"
    fast_paths: _fast_paths.FastPaths = _fast_paths.FastPaths()
    batched: bool = False


def _all_finite(tree):
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.array(True)


def _scan_rollout(term, solver, y0, args, t0, dt, n_saves, save_every, progress, jump=None,
                  project=None):
    """Fixed steps with diffrax's solver step; returns the states at the n_saves + 1 samples.
    jump: None, or (period, f) with f(t, y) the state after a digital controller's sample,
    applied after every `period`-th step (`jaxctrl.digital`). project: None, or y -> y applied
    after every step (a speed limit's clip, `jaxctrl.speed_limit`)."""
    state0 = solver.init(term, t0, t0 + dt, y0, args)
    dtype = jnp.result_type(*jax.tree_util.tree_leaves(y0))
    dt_arr = jnp.asarray(dt, dtype=dtype)

    def one_step(carry, _):
        i, y, solver_state = carry
        t = t0 + i.astype(dtype) * dt_arr
        y1, _, _, solver_state, _ = solver.step(
            term, t, t + dt_arr, y, args, solver_state, made_jump=False
        )
        if project is not None:
            y1 = project(y1)
        if jump is not None:
            period, sample_at = jump
            sampled = sample_at(t + dt_arr, y1)
            at_sample = (i + 1) % period == 0
            y1 = jax.tree_util.tree_map(lambda a, b: jnp.where(at_sample, a, b), sampled, y1)
        return (i + 1, y1, solver_state), None

    @jax.checkpoint
    def block(carry, _):
        carry, _ = lax.scan(one_step, carry, None, length=save_every)
        return carry, carry[1]

    carry = (jnp.zeros((), dtype=jnp.int32), y0, state0)
    if progress is None:
        _, ys = lax.scan(block, carry, None, length=n_saves)
    else:
        # ~100 reports from an outer scan over chunks of blocks: a report inside every block
        # (a `cond` around the callback) slowed one rollout by half
        chunks = min(100, n_saves)
        per_chunk, rest = divmod(n_saves, chunks)

        def chunk(carry, c):
            carry, ys = lax.scan(block, carry, None, length=per_chunk)
            jax.debug.callback(progress, (c + 1) * per_chunk / n_saves, ordered=False)
            return carry, ys

        carry, ys = lax.scan(chunk, carry, jnp.arange(chunks))
        ys = jax.tree_util.tree_map(lambda a: a.reshape((a.shape[0] * a.shape[1],) + a.shape[2:]), ys)
        if rest:
            _, tail = lax.scan(block, carry, None, length=rest)
            ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), ys, tail)
    return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), y0, ys)


def _diffeqsolve_rollout(term, solver, y0, args, ts, dt, options: _Options):
    controller = options.stepsize_controller
    if controller is None:
        controller = (diffrax.PIDController(rtol=options.rtol, atol=options.atol)
                      if is_adaptive(options.solver) else diffrax.ConstantStepSize())
    sol = diffrax.diffeqsolve(
        term, solver, ts[0], ts[-1], dt, y0, args=args,
        saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller,
        max_steps=options.max_steps, throw=False,
        # forward mode: diffrax's checkpointed adjoint is a custom_vjp, which jvp cannot enter
        adjoint=diffrax.ForwardMode() if options.autodiff == "forward" else diffrax.RecursiveCheckpointAdjoint(),
    )
    failed = sol.result != diffrax.RESULTS.successful
    stats = {k: jnp.asarray(sol.stats[k], jnp.int32) for k in ("num_steps", "num_rejected_steps")}
    return sol.ys, failed, stats


@filter_jit  # equinox.filter_jit, a shared array passed once
def _simulate(scenario: Scenario, controller: AbstractController, options: _Options):
    n_steps = scenario.n_steps
    n_saves = n_steps // options.save_every
    dtype = jnp.result_type(scenario.q0)
    t0 = jnp.asarray(scenario.t0, dtype=dtype)
    dt = scenario.dt
    ts = t0 + jnp.arange(n_saves + 1, dtype=dtype) * (dt * options.save_every)
    y0 = (scenario.plant.initial_state(scenario.q0, scenario.qd0), controller.init(scenario))
    bad_mass_matrix = mass_matrix_is_bad(scenario.plant, scenario.q0)
    if bad_mass_matrix is not None:  # traced parameters: checked when the rollout runs
        y0 = eqx.error_if(y0, bad_mass_matrix, mass_matrix_message(scenario.plant))
    fast = options.fast_paths.for_rollout(options.batched, scenario.n_dof)
    with _fast_paths.kernels.active(fast):  # the kernels' fast forms for this trace
        return _rollout(scenario, controller, options, fast, y0, t0, dt, ts, n_saves)


def _rollout(scenario, controller, options, fast, y0, t0, dt, ts, n_saves):
    # a batched rollout's solver carries the state entry by entry (fast_paths.entries)
    layout = EntryLayout.of(y0) if fast.entry_state else None
    if layout is not None:
        y0 = layout.split(y0)
        vector_field = lambda t, y, args: layout.split(closed_loop.vector_field(t, layout.join(y), args))  # noqa: E731
    else:
        vector_field = closed_loop.vector_field
    term = diffrax.ODETerm(vector_field)
    args = (scenario, controller)
    solver = make_solver(options.solver, options.autodiff, fast)
    failed = jnp.array(False)
    jump = None
    if isinstance(controller, Digital):
        def sample_at(t, y):
            y = layout.join(y) if layout is not None else y
            plant_state, ctrl_state = y
            m = Measurement(*scenario.plant.measure(plant_state))
            y = (plant_state, controller.sample(t, m, scenario.reference(t), ctrl_state))
            return layout.split(y) if layout is not None else y
        jump = (controller.period_steps, sample_at)
    project = None
    if scenario.speed_limit is not None:
        def project(y):
            (q, qd), ctrl_state = layout.join(y) if layout is not None else y
            y = ((q, clipped_speed(qd, scenario.speed_limit)), ctrl_state)
            return layout.split(y) if layout is not None else y
    if _scanned(options.solver, options.stepsize_controller, options.engine):
        ys = _scan_rollout(term, solver, y0, args, t0, dt, n_saves, options.save_every,
                           options.progress, jump, project)
        stats = {"num_steps": jnp.asarray(scenario.n_steps, jnp.int32),
                 "num_rejected_steps": jnp.asarray(0, jnp.int32)}
    else:
        ys, failed, stats = _diffeqsolve_rollout(term, solver, y0, args, ts, dt, options)
    if layout is not None:
        ys = jax.vmap(layout.join)(ys)
    signals = jax.vmap(lambda t, y: closed_loop.sample(t, y, args))(ts, ys)
    bounded = (jnp.max(jnp.abs(signals["q"])) <= options.divergence_bound) & (
        jnp.max(jnp.abs(signals["qd"])) <= options.divergence_bound)
    finite = _all_finite(ys) & _all_finite(signals["tau"]) & bounded
    status = jnp.where(failed, STATUS_SOLVER_FAILED, jnp.where(finite, STATUS_OK, STATUS_NONFINITE))
    return Trajectory(
        ts=ts, q=signals["q"], qd=signals["qd"], q_ref=signals["q_ref"], qd_ref=signals["qd_ref"],
        tau=signals["tau"], tau_d=signals["tau_d"], outputs=signals["outputs"],
        controller_state=ys[1], status=status.astype(jnp.int32), stats=stats,
    )


def _scanned(solver, stepsize_controller, engine) -> bool:
    """Whether the rollout steps in `lax.scan` (fixed steps, engine "scan")."""
    return engine == "scan" and stepsize_controller is None and not is_adaptive(solver)


def _cast(tree, dtype):
    def cast(x):
        if eqx.is_array(x) and jnp.issubdtype(x.dtype, jnp.floating):
            return x.astype(dtype)
        return x

    return jax.tree_util.tree_map(cast, tree)


def simulate(
    scenario: Scenario,
    controller: AbstractController,
    *,
    solver="rk4",
    stepsize_controller=None,
    engine: str = "scan",
    save_every: int = 1,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 1_000_000,
    divergence_bound: float = 1e6,
    dtype=None,
    progress: Optional[Callable[[float], None]] = None,
    autodiff: str = "reverse",
    batched: bool = False,
    fast_paths="auto",
    compiler_options: Optional[dict] = None,
) -> Trajectory:
    """Simulate `controller` on `scenario` over [t0, t1]; returns a `Trajectory`.

    solver: a name, fixed step "rk4" (default), "euler", "heun", "midpoint", "ralston" at
        `scenario.dt` (stages unrolled with the fast paths, see `_solvers.make_solver`),
        "rk4_unrolled", "rk4_erk" (RK4 on diffrax's stage loop); adaptive "tsit5", "dopri5",
        "dopri8", "bosh3" (PID step-size controller, `rtol`, `atol`, initial step
        `scenario.dt`, at most `max_steps` steps); or any diffrax solver object, stepped at
        `scenario.dt` unless a `stepsize_controller` is given (`solver=diffrax.Heun()` gives
        the numbers of `solver="heun"`).
    stepsize_controller: a diffrax step-size controller (e.g. `diffrax.PIDController(rtol=
        1e-6, atol=1e-8)`): the solve goes through `diffrax.diffeqsolve` with it.
    engine: "scan" (fixed-step solvers stepped in `lax.scan`) or "diffeqsolve".
    save_every: record every k-th step (the number of steps must be a multiple of k).
    divergence_bound: a rollout whose |q| or |qd| exceeds it is reported diverged (status 1).
    dtype: cast the scenario, controller and state to this floating dtype (e.g. float32).
    progress: a function of the completed fraction, called about 100 times (engine "scan").
    autodiff: "reverse" (default; `jax.grad` works) or "forward" (for `jax.jvp` /
        `jax.jacfwd`, with every solver and both engines: plain `lax` loops over diffrax's
        stages and, through `diffeqsolve`, diffrax's `ForwardMode` adjoint; reverse mode then
        does not work). With the default, a jvp through diffrax's stage loop or `diffeqsolve`
        fails with JAX's "can't apply forward-mode autodiff (jvp) to a custom_vjp function".
    batched: True when this rollout is one of a vmapped batch (`tune.evaluate`, `tune.run`
        and `tune.gradients` say so): selects the fast paths that pay only in a batch
        (vectorised sin/cos, the state entry by entry). The values agree to rounding.
    fast_paths: "auto" (the CPU fast paths on the CPU backend), True, False or a
        `jaxctrl.fast_paths.FastPaths` (see there); the values agree to rounding.
    compiler_options: XLA options for this call's compilation (e.g.
        `jaxctrl.compiler_options()`); inside jit, vmap or grad they cannot take effect and
        are refused (ValueError): pass them to the outer `jax.jit` then.

    Works under `jax.jit`, `jax.vmap` (over gains, plants, disturbances), `jax.grad` and, with
    `autodiff="forward"`, `jax.jvp`: the program is the same under each.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"simulate: parameter 'scenario' must be a jaxctrl Scenario, got {type(scenario).__name__}")
    if not isinstance(controller, AbstractController):
        raise ValueError(f"simulate: parameter 'controller' must be a jaxctrl controller, got {type(controller).__name__}")
    if isinstance(solver, str):
        check_choice("simulate", "solver", solver, SOLVERS)
    elif not isinstance(solver, diffrax.AbstractSolver):
        raise ValueError("simulate: parameter 'solver' must be a solver name "
                         f"{list(SOLVERS)} or a diffrax solver, got {type(solver).__name__}")
    if stepsize_controller is not None and not isinstance(
            stepsize_controller, diffrax.AbstractStepSizeController):
        raise ValueError("simulate: parameter 'stepsize_controller' must be a diffrax step-size "
                         f"controller or None, got {type(stepsize_controller).__name__}")
    check_choice("simulate", "engine", engine, ("scan", "diffeqsolve"))
    check_choice("simulate", "autodiff", autodiff, ("reverse", "forward"))
    if not isinstance(batched, bool):
        raise ValueError(f"simulate: parameter 'batched' must be True or False, got {batched!r}")
    if compiler_options is not None and not isinstance(compiler_options, dict):
        raise ValueError("simulate: parameter 'compiler_options' must be a dict of XLA options "
                         f"or None, got {type(compiler_options).__name__}")
    if not isinstance(save_every, (int, np.integer)) or save_every < 1:
        raise ValueError(f"simulate: parameter 'save_every' must be an integer >= 1, got {save_every!r}")
    if scenario.n_steps % save_every != 0:
        raise ValueError(
            f"simulate: parameter 'save_every' ({save_every}) must divide the number of steps "
            f"({scenario.n_steps} = (t1 - t0) / dt)"
        )
    check_positive("simulate", "rtol", rtol)
    check_positive("simulate", "atol", atol)
    check_positive("simulate", "divergence_bound", divergence_bound)
    if not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"simulate: parameter 'max_steps' must be an integer >= 1, got {max_steps!r}")
    model_dof = controller.model.n_dof
    if model_dof != scenario.n_dof:
        raise ValueError(
            f"simulate: the controller was built for {model_dof} joints, the scenario's plant "
            f"has {scenario.n_dof}"
        )
    if dtype is not None:
        if not jnp.issubdtype(dtype, jnp.floating):
            raise ValueError(f"simulate: parameter 'dtype' must be a floating dtype, got {dtype!r}")
        scenario, controller = _cast((scenario, controller), dtype)
    if scenario.speed_limit is not None and not _scanned(solver, stepsize_controller, engine):
        raise ValueError("simulate: a scenario with a speed_limit needs a fixed-step solver with "
                         f"engine='scan' (the speed is clipped after every step), got "
                         f"solver={solver!r}, engine={engine!r}")
    if scenario.sampling is not None and scenario.sampling.saturation_only:
        controller = Saturated(controller, scenario.sampling.torque_limit)  # the actuator's limit
    elif scenario.sampling is not None:
        if not _scanned(solver, stepsize_controller, engine):
            raise ValueError("simulate: a scenario with sampling (sample_rate, quantisation, "
                             "torque_limit, noise) needs a fixed-step solver with engine='scan', "
                             f"got solver={solver!r}, engine={engine!r}")
        controller = Digital(controller, scenario.sampling, scenario.dt)
    options = _Options(solver, stepsize_controller, engine, int(save_every), float(rtol),
                       float(atol), int(max_steps), float(divergence_bound), progress, autodiff,
                       _fast_paths.resolve(fast_paths), batched)
    if is_concrete((scenario.plant, scenario.q0)):  # concrete parameters: refused before compiling
        with jax.ensure_compile_time_eval():  # inside an outer jit too: computed now
            bad = mass_matrix_is_bad(scenario.plant, scenario.q0)
        if bad is not None and bool(bad):
            raise ValueError(mass_matrix_message(scenario.plant))
    return _simulate(scenario, share_plant(controller, scenario.plant), options,
                     compiler_options=compiler_options)


def share_plant(controller: AbstractController, plant) -> AbstractController:
    """`controller` with every manipulator model inside it that equals `plant` replaced by
    `plant` itself (the nominal case), so that one vector-field evaluation computes D(q), C
    and G once for both; a model that differs (parameter uncertainty) is kept."""
    if not isinstance(plant, AbstractManipulator):
        return controller
    return jax.tree_util.tree_map(
        lambda m: plant if isinstance(m, AbstractManipulator) and same_module(m, plant) else m,
        controller, is_leaf=lambda x: isinstance(x, AbstractManipulator))
