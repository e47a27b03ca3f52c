"""Input validation shared by the solvers, and the lowest-index tie-break ``argmax``.

Invalid inputs (not 2-D, empty, non-finite, mismatched shapes, bad indices) raise
``ValueError``.
"""

from __future__ import annotations

import numpy as np

Profile = tuple[int, int]


def argmax(values: object) -> int:
    """Index of the largest entry of a 1-D finite array; ties go to the LOWEST index.

    This is ``numpy.argmax``'s documented behaviour (first occurrence), made explicit
    because every decision rule of the solvers relies on it for determinism.
    """
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"argmax needs a non-empty 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("argmax needs finite values (no NaN/inf)")
    return int(np.argmax(arr))


def as_matrix(M: object, name: str) -> np.ndarray:
    """Return ``M`` as a non-empty, finite, 2-D float array or raise ValueError."""
    arr = np.asarray(M, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array, got {arr.ndim} dimension(s)")
    if arr.size == 0:
        raise ValueError(f"{name} must be non-empty, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values (no NaN/inf)")
    return arr


def as_pair(A: object, B: object, names: tuple[str, str] = ("A", "B")) -> tuple:
    """Validate a bimatrix game: two finite 2-D arrays of the same shape."""
    A_arr, B_arr = as_matrix(A, names[0]), as_matrix(B, names[1])
    if A_arr.shape != B_arr.shape:
        raise ValueError(
            f"{names[0]} and {names[1]} must have the same shape, "
            f"got {A_arr.shape} and {B_arr.shape}"
        )
    return A_arr, B_arr


def check_index(k: object, size: int, name: str) -> int:
    """Return ``k`` as an int in ``[0, size)`` or raise ValueError."""
    if isinstance(k, bool) or not isinstance(k, int | np.integer):
        raise ValueError(f"{name} must be an integer index, got {k!r}")
    if not 0 <= int(k) < size:
        raise ValueError(f"{name}={k} is out of range for {size} strategies")
    return int(k)


def check_positive_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_shape(shape: object) -> Profile:
    """Validate a ``(m, n)`` pair of positive strategy counts."""
    try:
        m, n = shape  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"shape must be a pair (m, n), got {shape!r}") from None
    return check_positive_int(m, "shape[0]"), check_positive_int(n, "shape[1]")


def check_profile(profile: object, shape: Profile, name: str = "start") -> Profile:
    try:
        i, j = profile  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (i, j), got {profile!r}") from None
    return check_index(i, shape[0], f"{name}[0]"), check_index(j, shape[1], f"{name}[1]")


def check_rng(rng: object) -> np.random.Generator:
    """``None`` means a fresh ``default_rng(0)``: reproducible, no global state."""
    if rng is None:
        return np.random.default_rng(0)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator or None, got {type(rng)}")
    return rng
