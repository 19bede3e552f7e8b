"""Thesis plants by name: `names()` and `make(name, **params)`.

Thesis parameter values are the defaults; any can be overridden by keyword, and a non-positive
mass, length or inertia raises `ValueError` naming the parameter.

Example:
    >>> import jaxctrl
    >>> arm = jaxctrl.plants.make("two_link", m2=12.0)
    >>> arm.n_dof
    2
"""

from __future__ import annotations

import inspect
from typing import Callable

import jax.numpy as jnp

from .._validation import check_positive, check_unknown
from ..friction import Friction
from ._base import AbstractManipulator as AbstractManipulator
from ._base import AbstractPlant as AbstractPlant
from ._base import make_friction
from ._lagrangian import AbstractLagrangianManipulator as AbstractLagrangianManipulator
from ._lagrangian import planar_chain_energies as planar_chain_energies
from ._lagrangian import point_mass_kinetic as point_mass_kinetic
from .otdirm import Otdirm as Otdirm
from .otdirm import OtdirmLagrangian as OtdirmLagrangian
from .otdirm import OtdirmPublished as OtdirmPublished
from .planar_chain import PlanarChain as PlanarChain
from .planar_chain import PlanarChainLagrangian as PlanarChainLagrangian
from .single_link import SingleLinkFlexible as SingleLinkFlexible
from .single_link import SingleLinkRigid as SingleLinkRigid
from .kinematic_tree import KinematicTree as KinematicTree
from .two_link import TwoLink as TwoLink
from .urdf import ROBOTS as ROBOTS
from .urdf import from_urdf as from_urdf
from .urdf import robot as robot


def single_link_rigid(Jm=9e-4, Ja=10.9, fm=6.3e-2, r=1 / 118) -> SingleLinkRigid:
    """Rigid two-mass single-link robot (1.10), §2.3 values."""
    return SingleLinkRigid(Jm=Jm, Ja=Ja, fm=fm, r=r)


def single_link_flexible(
    Jm=9e-4, Ja=10.9, fm=6.3e-2, ka=1.5e5, da=70.0, r=1 / 118
) -> SingleLinkFlexible:
    """Flexible two-mass single-link robot (1.11)-(1.17), §2.3 values."""
    return SingleLinkFlexible(Jm=Jm, Ja=Ja, fm=fm, ka=ka, da=da, r=r)


def _positive(owner, **values):
    for name, value in values.items():
        check_positive(owner, name, value)


def two_link(m1=10.0, m2=10.0, L1=0.5, L2=0.5, g=9.8, friction=None) -> TwoLink:
    """2-DOF arm (3.24), §3.4 values; frictionless by default (§3.4 states none)."""
    _positive("two_link", m1=m1, m2=m2, L1=L1, L2=L2)
    fr = make_friction("two_link", friction, 2, Friction.none(2))
    return TwoLink(m1=m1, m2=m2, L1=L1, L2=L2, g=g, joint_friction=fr, name="two_link")


def two_link_lab(m1=0.484, m2=0.310, L1=0.22, L2=0.328, g=9.8, friction=None) -> TwoLink:
    """The §4.8.2 laboratory 2-link arm: model (3.24), friction 0.2/0.4 qd + 0.12/0.16 sign(qd)."""
    _positive("two_link_lab", m1=m1, m2=m2, L1=L1, L2=L2)
    default = Friction(viscous=[0.2, 0.4], coulomb=[0.12, 0.16])
    fr = make_friction("two_link_lab", friction, 2, default)
    return TwoLink(m1=m1, m2=m2, L1=L1, L2=L2, g=g, joint_friction=fr, name="two_link_lab")


def three_link_planar(
    m1=5.4, m2=29.5, m3=18.5, L1=0.58, L2=0.5, L3=0.79, g=9.8, friction=None
) -> PlanarChain:
    """3-DOF planar arm of §3.5; friction c qd + c sign(qd), c = 5, 10, 15."""
    _positive("three_link_planar", m1=m1, m2=m2, m3=m3, L1=L1, L2=L2, L3=L3)
    default = Friction(viscous=[5.0, 10.0, 15.0], coulomb=[5.0, 10.0, 15.0])
    fr = make_friction("three_link_planar", friction, 3, default)
    return PlanarChain(masses=jnp.stack(jnp.broadcast_arrays(m1, m2, m3)).astype(float),
                       lengths=jnp.stack(jnp.broadcast_arrays(L1, L2, L3)).astype(float),
                       g=g, friction=fr, name="three_link_planar")


_OTDIRM_FRICTION = dict(viscous=[20.0, 4.0, 4.0], coulomb=[0.8, 0.16, 0.16])


def otdirm(m1=3.0, m2=2.0, m3=2.5, L1=0.14, L2=0.32, g=9.81, friction=None) -> Otdirm:
    """Lagrangian-consistent OTDIRM (docs/thesis-readings.md, reading 1), Table 4.8.1 values and §4.5 friction."""
    _positive("otdirm", m1=m1, m2=m2, m3=m3, L1=L1, L2=L2)
    fr = make_friction("otdirm", friction, 3, Friction(**_OTDIRM_FRICTION))
    return Otdirm(m1=m1, m2=m2, m3=m3, L1=L1, L2=L2, g=g, joint_friction=fr)


def otdirm_published(
    m1=3.0, m2=2.0, m3=2.5, L1=0.14, L2=0.32, g=9.81, friction=None
) -> OtdirmPublished:
    """OTDIRM (4.58) as printed; not a valid Euler-Lagrange model (see `OtdirmPublished`)."""
    _positive("otdirm_published", m1=m1, m2=m2, m3=m3, L1=L1, L2=L2)
    fr = make_friction("otdirm_published", friction, 3, Friction(**_OTDIRM_FRICTION))
    return OtdirmPublished(m1=m1, m2=m2, m3=m3, L1=L1, L2=L2, g=g, joint_friction=fr)


_REGISTRY: dict[str, Callable[..., AbstractPlant]] = {
    "single_link_rigid": single_link_rigid,
    "single_link_flexible": single_link_flexible,
    "two_link": two_link,
    "two_link_lab": two_link_lab,
    "three_link_planar": three_link_planar,
    "otdirm": otdirm,
    "otdirm_published": otdirm_published,
}


def names() -> list[str]:
    """The registered plant names."""
    return list(_REGISTRY)


def parameters(name: str) -> dict[str, object]:
    """The overridable parameters of plant `name` with their thesis defaults."""
    factory = _factory(name)
    return {
        p.name: p.default for p in inspect.signature(factory).parameters.values()
    }


def _factory(name: str):
    if name not in _REGISTRY:
        raise ValueError(f"unknown plant {name!r}; valid plants are {names()}")
    return _REGISTRY[name]


def make(name: str, **params) -> AbstractPlant:
    """Build plant `name` with thesis defaults, overridden by `params`."""
    factory = _factory(name)
    check_unknown(f"plant {name!r}", params, inspect.signature(factory).parameters)
    return factory(**params)
