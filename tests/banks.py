"""Rows of batched pytrees, for checking one batch row against the float64 reference."""

import numpy as np


def row(tree, i):
    """Element i of a batched pytree, as float64 numpy (for the reference)."""
    return {k: np.asarray(getattr(tree, k)[i], np.float64 if getattr(tree, k).dtype.kind == "f"
                          else np.int64) for k in tree.__dataclass_fields__
            if getattr(tree, k) is not None}
