"""Engines of the zero-order-hold simulation.

* :mod:`phalanx.engines.numpy` -- the specification: the maths core's numpy functions, a
  Python loop over time, vectorized over robots;
* :mod:`phalanx.engines.numba` -- the same maths compiled into one fused kernel per chunk of
  steps, parallel over robots (extra ``[fast]``).

Both take the same inputs: leader samples per step, offsets, per-robot parameters flattened
or shaped (..., N), and they hand each chunk of recorded samples to a recorder.
"""

__all__ = ["numba_available"]


def numba_available() -> bool:
    """Whether the numba engine can be used (numba importable)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True
