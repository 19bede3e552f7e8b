"""Function approximators used by the adaptive controllers."""

from .rbf import RBFLayer as RBFLayer
