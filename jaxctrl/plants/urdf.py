"""Any fixed-base arm from its URDF: `from_urdf(source)` -> a `KinematicTree`.

The file is parsed by yourdfpy (a maintained URDF parser; `pip install jaxctrl[urdf]`), meshes
not loaded. From the root link, every revolute, continuous or prismatic joint becomes one
actuated joint (q in depth-first order, parents first: `joint_names`), and every fixed joint
merges its child link into the body above it (masses added, centres of mass averaged, inertias
moved by the parallel-axis theorem). A mimic joint is an independent joint, as in Pinocchio's
`buildModelFromUrdf` with mimic=False. `<dynamics damping friction>` become the joint's
viscous and Coulomb friction; position, velocity and effort limits are carried on the plant
(NaN where the file gives none; a continuous joint has no position limits).
"""

from __future__ import annotations

import io
import os
from typing import Optional, Sequence

import jax.numpy as jnp
import numpy as np

from .. import step_size
from ..friction import Friction
from .kinematic_tree import PRISMATIC, REVOLUTE, KinematicTree

_ACTUATED = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}


def from_urdf(source, *, gravity: Sequence[float] = (0.0, 0.0, -9.81), root: Optional[str] = None,
              tip: Optional[str] = None, friction: bool = True, name: Optional[str] = None) -> KinematicTree:
    """The arm of a URDF file (a path, or the XML text itself) as a `KinematicTree`.

    gravity: the gravity vector in the root link's frame (m/s^2).
    root, tip: link names. `root` (default: the link that is no joint's child) is the fixed
        base; with `tip`, only the chain of joints from root to tip is kept.
    friction: take `<dynamics damping friction>` as the joints' viscous and Coulomb friction
        (False: frictionless joints).

    Example:
        >>> arm = jaxctrl.plants.from_urdf("panda.urdf")          # doctest: +SKIP
        >>> arm.joint_names[:2], arm.n_dof                          # doctest: +SKIP
        (('panda_joint1', 'panda_joint2'), 9)
    """
    robot = _parse(source)
    joints = list(robot.joints)
    for joint in joints:
        if joint.type == "floating":
            raise ValueError(f"from_urdf: joint {joint.name!r} is floating: a floating base is not "
                             "supported (jaxctrl's arms have a fixed base)")
        if joint.type not in _ACTUATED and joint.type != "fixed":
            raise ValueError(f"from_urdf: joint {joint.name!r} has type {joint.type!r}; supported "
                             "types are revolute, continuous, prismatic and fixed")
    gravity = np.asarray(gravity, dtype=float)
    if gravity.shape != (3,):
        raise ValueError(f"from_urdf: parameter 'gravity' must be a 3-vector, got shape {gravity.shape}")
    links = {link.name: link for link in robot.links}
    children = {}
    for joint in joints:
        children.setdefault(joint.parent, []).append(joint)
    root = _root(links, joints, root)
    keep = _chain(joints, root, tip, links) if tip is not None else None

    bodies = []  # dicts: parent, joint, transform from the parent body, the merged inertia
    base = _Inertia()

    def visit(link_name, body, T):
        (base if body < 0 else bodies[body]["inertia"]).add(links[link_name].inertial, T)
        for joint in children.get(link_name, []):
            if keep is not None and joint.name not in keep:
                continue
            T_joint = T @ np.asarray(joint.origin if joint.origin is not None else np.eye(4))
            if joint.type == "fixed":
                visit(joint.child, body, T_joint)
                continue
            bodies.append(dict(parent=body, joint=joint, transform=T_joint, inertia=_Inertia()))
            visit(joint.child, len(bodies) - 1, np.eye(4))

    visit(root, -1, np.eye(4))
    if not bodies:
        raise ValueError(f"from_urdf: no revolute, continuous or prismatic joint below link {root!r}")
    return _tree(bodies, gravity, friction, name or getattr(robot, "name", None) or "urdf_arm")


def _parse(source):
    try:
        import yourdfpy
    except ImportError as err:  # pragma: no cover - the extra is part of the test install
        raise ImportError("from_urdf needs yourdfpy: pip install 'jaxctrl[urdf]'") from err
    options = dict(build_scene_graph=False, load_meshes=False, build_collision_scene_graph=False,
                   load_collision_meshes=False)
    if isinstance(source, (str, os.PathLike)) and os.path.isfile(source):
        return _load(yourdfpy, os.fspath(source), os.fspath(source), options)
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return _load(yourdfpy, io.StringIO(source), "the URDF text", options)
    raise ValueError(f"from_urdf: parameter 'source' must be a path to a URDF file or its XML "
                     f"text, got {str(source)[:80]!r} (no such file)")


def _load(yourdfpy, source, label, options):
    try:
        return yourdfpy.URDF.load(source, **options).robot
    except Exception as err:  # yourdfpy raises what its XML reader meets (KeyError, lxml errors)
        raise ValueError(f"from_urdf: {label} is not a URDF robot yourdfpy can read "
                         f"({type(err).__name__}: {err})") from err


def _root(links, joints, root):
    if root is not None:
        if root not in links:
            raise ValueError(f"from_urdf: parameter 'root' names no link: {root!r}")
        return root
    roots = sorted(set(links) - {j.child for j in joints})
    if len(roots) != 1:
        raise ValueError(f"from_urdf: the URDF must have one root link, found {roots}; pass root=")
    return roots[0]


def _chain(joints, root, tip, links):
    """The names of the joints from root down to tip."""
    if tip not in links:
        raise ValueError(f"from_urdf: parameter 'tip' names no link: {tip!r}")
    parent_joint = {j.child: j for j in joints}
    names, link = set(), tip
    while link != root:
        if link not in parent_joint:
            raise ValueError(f"from_urdf: link {tip!r} is not below the root link {root!r}")
        names.add(parent_joint[link].name)
        link = parent_joint[link].parent
    return names


class _Inertia:
    """Mass, centre of mass and inertia about it (body axes), merged link by link."""

    def __init__(self):
        self.mass, self.com, self.inertia = 0.0, np.zeros(3), np.zeros((3, 3))

    def add(self, inertial, T):
        """Add a link's <inertial>, the link's frame placed in the body's by T (4x4)."""
        if inertial is None:
            return
        T_in = T @ np.asarray(inertial.origin if inertial.origin is not None else np.eye(4))
        R, c, m = T_in[:3, :3], T_in[:3, 3], float(inertial.mass or 0.0)
        inertia = R @ np.asarray(inertial.inertia if inertial.inertia is not None
                                 else np.zeros((3, 3)), dtype=float) @ R.T
        if m == 0.0:  # a massless link's rotational inertia still counts (as in Pinocchio)
            self.inertia = self.inertia + inertia
            return
        total = self.mass + m
        com = (self.mass * self.com + m * c) / total
        self.inertia = (_shifted(self.inertia, self.mass, self.com - com)
                        + _shifted(inertia, m, c - com))
        self.mass, self.com = total, com


def _shifted(inertia, mass, d):
    """Parallel axis: the inertia about a point at -d from the centre of mass."""
    return inertia + mass * (d @ d * np.eye(3) - np.outer(d, d))


def _number(value, default=0.0):
    return default if value is None else float(value)


def _tree(bodies, gravity, friction, name):
    n = len(bodies)
    joints = [b["joint"] for b in bodies]
    axes = []
    for joint in joints:
        axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        norm = np.linalg.norm(axis)
        if norm == 0:
            raise ValueError(f"from_urdf: joint {joint.name!r} has a zero axis")
        axes.append(axis / norm)
    limits = [j.limit for j in joints]
    lower_upper = [(np.nan, np.nan) if (j.type == "continuous" or lim is None)
                   else (_number(lim.lower, np.nan), _number(lim.upper, np.nan))
                   for j, lim in zip(joints, limits)]
    damping = [_number(getattr(j.dynamics, "damping", None)) if j.dynamics else 0.0 for j in joints]
    coulomb = [_number(getattr(j.dynamics, "friction", None)) if j.dynamics else 0.0 for j in joints]
    inertias = [b["inertia"] for b in bodies]
    fields = dict(
        masses=jnp.asarray([x.mass for x in inertias]),
        coms=jnp.asarray(np.stack([x.com for x in inertias])),
        inertias=jnp.asarray(np.stack([[x.inertia[0, 0], x.inertia[1, 1], x.inertia[2, 2],
                                        x.inertia[0, 1], x.inertia[0, 2], x.inertia[1, 2]]
                                       for x in inertias])),
        tree_rotations=np.stack([b["transform"][:3, :3].T for b in bodies]),
        tree_translations=np.stack([b["transform"][:3, 3] for b in bodies]),
        axes=np.stack(axes),
        gravity_vector=gravity,
        position_limits=jnp.asarray(lower_upper, dtype=float),
        velocity_limits=jnp.asarray([_number(getattr(lim, "velocity", None), np.nan) for lim in limits]),
        effort_limits=jnp.asarray([_number(getattr(lim, "effort", None), np.nan) for lim in limits]),
        joint_friction=(Friction(viscous=jnp.asarray(damping), coulomb=jnp.asarray(coulomb))
                        if friction else Friction.none(n)),
        parents=tuple(b["parent"] for b in bodies),
        joint_types=tuple(_ACTUATED[j.type] for j in joints),
        joint_names=tuple(j.name for j in joints),
        name=name,
    )
    tree = KinematicTree(**fields)
    effort = np.asarray(tree.effort_limits)
    if not np.all(np.isfinite(effort) & (effort > 0)):
        return tree
    lower, upper = np.asarray(tree.position_limits).T
    centre = np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)
    D = np.asarray(tree.mass_matrix(jnp.asarray(centre)))  # eager: no compile at load time
    try:  # a massless sub-chain leaves D singular: then no sizing (controllers/_sized.py)
        accelerations = np.abs(np.linalg.solve(D, effort))
    except np.linalg.LinAlgError:
        return tree
    if not np.all(np.isfinite(accelerations)):
        return tree
    # the rates the step and the sizing use, kept for copies whose parameters are traced
    rates = (step_size.friction_rate(tree), step_size.inverse_inertia(tree))
    return KinematicTree(**fields, effort_accelerations=accelerations,
                         nominal_rates=rates if np.all(np.isfinite(rates)) else None)


# the arms of example-robot-data (`pip install 'jaxctrl[robots]'`), by name
ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "talos_left_arm": "talos_data/robots/talos_left_arm.urdf",
}


def robot_path(name: str) -> str:
    """The path of robot `name`'s URDF in example-robot-data."""
    if name not in ROBOTS:
        raise ValueError(f"robot: unknown robot {name!r}; known robots are {sorted(ROBOTS)}")
    import importlib.metadata

    try:
        distribution = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as err:
        raise ImportError("robot() needs example-robot-data: pip install 'jaxctrl[robots]'") from err
    root = distribution.locate_file("cmeel.prefix/share/example-robot-data/robots")
    return os.fspath(root / ROBOTS[name])


def robot(name: str, **options) -> KinematicTree:
    """Robot `name` of example-robot-data (`ROBOTS`: panda, ur3, ur5, ur10, kinova, xarm7, z1,
    so100, ...) as a `KinematicTree`; `options` as for `from_urdf`.

    Example:
        >>> arm = jaxctrl.plants.robot("ur5")                  # doctest: +SKIP
        >>> arm.n_dof                                          # doctest: +SKIP
        6
    """
    return from_urdf(robot_path(name), **{"name": name, **options})
