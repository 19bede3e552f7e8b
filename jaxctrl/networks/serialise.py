"""Saving trained models: a one-line JSON header (kind, shapes, static fields, format) followed
by the arrays in equinox's leaf serialisation (`eqx.tree_serialise_leaves`). Loading builds a
skeleton from the header and reads the arrays into it; nothing in the file is executed."""

from __future__ import annotations

import json
import os
import tempfile

import equinox as eqx
import jax.numpy as jnp

from .anfis import ANFIS
from .mlp import MLP

_FORMAT = "jaxctrl-model-1"


class ExpOutput(eqx.Module):
    """exp(inner(x)): a model fitted to log values (positive gains spanning decades)."""

    inner: eqx.Module

    def __call__(self, x):
        return jnp.exp(self.inner(x))


def _header(model) -> dict:
    if isinstance(model, ExpOutput):
        return dict(_header(model.inner), exp_output=True)
    if isinstance(model, ANFIS):
        return dict(kind="ANFIS", mf=model.mf, premise=list(model.premise.shape),
                    consequent=list(model.consequent.shape))
    if isinstance(model, MLP):
        return dict(kind="MLP", W1=list(model.W1.shape), W2=list(model.W2.shape),
                    activation=model.activation, scalar_output=model.scalar_output)
    raise ValueError(f"networks.save_model: cannot save a {type(model).__name__} (ANFIS or MLP)")


def _skeleton(header: dict):
    if header.get("exp_output"):
        return ExpOutput(_skeleton({k: v for k, v in header.items() if k != "exp_output"}))
    if header.get("kind") == "ANFIS":
        return ANFIS(premise=jnp.zeros(header["premise"]), consequent=jnp.zeros(header["consequent"]),
                     mf=header["mf"])
    if header.get("kind") == "MLP":
        h, n_in = header["W1"]
        n_out = header["W2"][0]
        z = jnp.zeros
        return MLP(W1=z((h, n_in)), b1=z((h,)), W2=z((n_out, h)), b2=z((n_out,)), x_lo=z((n_in,)),
                   x_hi=z((n_in,)), y_lo=z((n_out,)), y_hi=z((n_out,)),
                   activation=header["activation"], scalar_output=header["scalar_output"])
    raise ValueError(f"unknown model kind {header.get('kind')!r}")


def save_model(path, model) -> None:
    """Write `model` (ANFIS or MLP) to `path` atomically."""
    header = dict(_header(model), format=_FORMAT)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".model-")
    with os.fdopen(fd, "wb") as fh:
        fh.write((json.dumps(header) + "\n").encode())
        eqx.tree_serialise_leaves(fh, model)
    os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide a shared result from its readers
    os.replace(tmp, path)


def load_model(path):
    """Read a model written by `save_model`; anything else is refused before it is read."""
    with open(path, "rb") as fh:
        line = fh.readline(4096)
        try:
            header = json.loads(line.decode())
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise ValueError(f"networks.load_model: {path!r} is not a jaxctrl model file") from None
        if not isinstance(header, dict) or header.get("format") != _FORMAT:
            raise ValueError(f"networks.load_model: {path!r} is not a jaxctrl model file")
        return eqx.tree_deserialise_leaves(fh, _skeleton(header))
