"""The two backends of the backend-neutral geometry: numpy and CasADi.

Every geometry function of :mod:`cagegrasp.kinematics.geometry` and
:mod:`cagegrasp.kinematics.fit` takes one of these as ``ops`` and never
branches on data, so the numeric path (numpy, vectorised over poses) and the
symbolic path (CasADi ``SX``) run the same lines. ``CA_VALUE`` is ``CA`` for a graph
that is evaluated only (no derivative guard in ``sqrt``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Union

import casadi as ca
import numpy as np

from cagegrasp.tolerances import DIV_EPS

if TYPE_CHECKING:
    from collections.abc import Sequence

BIG = 1.0e9  #: stands for +infinity (mm); larger than any hand


_abs, _greater, _where, _divide = np.abs, np.greater, np.where, np.true_divide


class _NumpyOps:
    """numpy backend: elementwise over arrays of poses."""

    name = "numpy"
    fmin = staticmethod(np.minimum)
    fmax = staticmethod(np.maximum)
    fabs = staticmethod(np.abs)
    where = staticmethod(np.where)

    @staticmethod
    def sqrt(x):
        return np.sqrt(np.maximum(x, 0.0))

    #: ``sqrt`` of an argument that is never negative by construction (a sum of squares):
    #: the same values as :meth:`sqrt` there, without the clamp
    sqrt_nonneg = staticmethod(np.sqrt)

    @staticmethod
    def stack(items):
        """Stack per-pose values (scalars, ``(N,)`` or ``(C, N)`` arrays) along a new axis 0
        (each copied into its rows of one new array; by :func:`float_rows` where every
        item is a float array of one length)."""
        fast = float_rows(items)
        if fast is not None:
            return fast
        arrs = [np.asarray(x, dtype=float) for x in items]
        shape = np.broadcast_shapes(*(a.shape[1:] if a.ndim == 2 else a.shape for a in arrs))
        out = np.empty((sum(a.shape[0] if a.ndim == 2 else 1 for a in arrs),) + shape)
        i = 0
        for a in arrs:
            if a.ndim == 2:
                out[i:i + a.shape[0]] = a
                i += a.shape[0]
            else:
                out[i] = a
                i += 1
        return out

    @staticmethod
    def max0(x):
        return np.max(x, axis=0)

    @staticmethod
    def min0(x):
        return np.min(x, axis=0)

    @staticmethod
    def safe_div(num, den):
        ok = _greater(_abs(den), DIV_EPS)   # the ufuncs called directly: ~1 us less a call
        return _where(ok, _divide(num, _where(ok, den, 1.0)), 0.0), ok


def float_rows(items: Sequence) -> np.ndarray | None:
    """``np.array(items)``: the rows of a ``(len(items), n)`` float array, copied, where every
    item is a 1-D array of one length ``n`` and the result is float; else ``None``. One
    call instead of a copy per item (the same array as :func:`stack_rows` and
    ``NP.stack`` give such items)."""
    if not items or not isinstance(items[0], np.ndarray) or items[0].ndim != 1:
        return None
    try:
        out = np.array(items)
    except ValueError:   # items of different shapes
        return None
    return out if out.ndim == 2 and out.dtype == np.float64 and out.shape[0] == len(items) else None


def stack_rows(values: Sequence[Value], n: int) -> np.ndarray:
    """Per-pose values (each a scalar or an array of ``n`` entries, of any shape) as the
    rows of a new ``(len(values), n)`` float array: ``np.vstack`` of their broadcasts,
    each copied into its row (by :func:`float_rows` where they are float arrays of ``n``)."""
    fast = float_rows(values)
    if fast is not None and fast.shape[1] == n:
        return fast
    out = np.empty((len(values), n))
    for i, v in enumerate(values):
        out[i] = v if np.ndim(v) <= 1 else np.ravel(v)
    return out


class _CasadiOps:
    """CasADi backend: symbolic SX/MX expressions."""

    name = "casadi"
    fmin = staticmethod(ca.fmin)
    fmax = staticmethod(ca.fmax)
    fabs = staticmethod(ca.fabs)

    @staticmethod
    def where(c, a, b):
        return ca.if_else(c, a, b)

    @staticmethod
    def sqrt(x):
        # sqrt(max(x, 0)) with a derivative that is 0, not NaN, where x <= 0: SX
        # if_else is arithmetic (both branches are evaluated and differentiated).
        pos = x > 0.0
        return ca.if_else(pos, ca.sqrt(ca.if_else(pos, x, 1.0)), 0.0)

    @staticmethod
    def sqrt_nonneg(x):
        """:meth:`sqrt` (the derivative guard at ``x = 0`` is still needed)."""
        return _CasadiOps.sqrt(x)

    @staticmethod
    def stack(items):
        return ca.vertcat(*items)

    max0 = staticmethod(ca.mmax)
    min0 = staticmethod(ca.mmin)

    @staticmethod
    def safe_div(num, den):
        ok = ca.fabs(den) > DIV_EPS
        return ca.if_else(ok, num / ca.if_else(ok, den, 1.0), 0.0), ok


class _CasadiValueOps(_CasadiOps):
    """CasADi backend for graphs that are only evaluated, never differentiated: ``sqrt`` is
    numpy's ``sqrt(max(x, 0))`` in two operations (the same values as :data:`NP` and
    :data:`CA`; :data:`CA` guards the derivative at ``x <= 0`` at five more), and
    ``sqrt_nonneg`` (of a sum of squares) one."""

    name = "casadi"

    @staticmethod
    def sqrt(x):
        return ca.sqrt(ca.fmax(x, 0.0))

    #: a sum of squares is never negative: plain ``sqrt``, one operation
    sqrt_nonneg = staticmethod(ca.sqrt)


#: A backend (the type of ``ops`` in the backend-neutral geometry).
Ops = Union[_NumpyOps, _CasadiOps]
#: A number of the backend-neutral geometry: a float, a numpy array over poses or a CasADi
#: expression (genuinely one of these, whichever backend runs).
Value = Union[float, np.ndarray, ca.SX, ca.MX]

NP = _NumpyOps()
CA = _CasadiOps()
CA_VALUE = _CasadiValueOps()  #: :data:`CA` for value-only graphs (:mod:`cagegrasp.optimize.pose_function`)
