"""jaxtyping aliases shared across the package."""

from typing import Union

from jaxtyping import Array, ArrayLike, Bool, Float, Int

Scalar = Float[Array, ""]
ScalarLike = Union[float, Float[ArrayLike, ""]]
Vector = Float[Array, " n"]
Matrix = Float[Array, "n n"]
Signal = Float[Array, "T ..."]

__all__ = ["Array", "ArrayLike", "Bool", "Float", "Int", "Scalar", "ScalarLike", "Vector", "Matrix", "Signal"]
