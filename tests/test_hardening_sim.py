"""Hardening of the newest surfaces: the certification's record, simulate, codesign, the
library's entry points, bounded inputs, signals (mm, deg).

Each case states the independent figure it checks: a hand-built sequence of the exact
check's answers (a stub), MuJoCo's own limit on a body's inertia, a design scaled by a
known factor, the exit-code contract of the command line.
"""

from __future__ import annotations

import dataclasses

import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.exceptions import ResourceLimitError
from cagegrasp.optimize import certify
from cagegrasp.optimize.problem import make_request

BASE = load_design("maeda2012")


# ----------------------------------------------------------------- the certification's record
@dataclasses.dataclass(frozen=True)
class _Answer:  # the fields certified_optimum reads and replaces
    q1: float
    q2: float
    foam: float
    margins: dict
    feasible: bool = True
    advice: str | None = None
    certified: dict | None = None
    solve_time_s: float = 0.0
    exact: object = None


class _Check:  # an exact check's answer at one pose and tolerance
    lo = hi = 40.0
    bound = lo_bound = fit_bound = escape_bound = 0.1
    pocket = True
    soft_bound = 0.0

    def __init__(self, pose, tol, verdict, soft_sup=None):
        self.pose, self.tol, self._verdict, self.soft_sup = pose, tol, verdict, soft_sup
        self.info = {"soft_witness": None if soft_sup is None else (1.0, 0.0, 5.0)}

    def verdict(self, r_min, r_max):
        return self._verdict

    def to_json(self, r_min, r_max):
        return {"pose": self.pose, "tolerance_of_check": self.tol, "verdict": self._verdict}


def test_the_certificate_belongs_to_the_answer_after_a_cut(monkeypatch):
    """undecided -> tighten -> fails -> cut -> new pose -> (finer check over the budget):
    the certificate reported is the new pose's, never the previous pose's."""
    A, B = (10.0, 20.0), (15.0, 25.0)
    script = {  # (pose, tolerance) -> the check's answer; None: over the budget
        (A, 0.25): _Check(A, 0.25, "undecided"),
        (A, 0.1): _Check(A, 0.1, "fails", soft_sup=45.0),
        (B, 0.25): _Check(B, 0.25, "undecided"),
        (B, 0.1): None,
    }
    calls = []

    def exact(design, q1, q2, foam, max_strain, tolerance, **budget):
        calls.append(((q1, q2), tolerance))
        ex = script[((q1, q2), tolerance)]
        if ex is None:
            raise ResourceLimitError("tolerance", tolerance, 3e9, 90.0, 2e9, 60.0, 0.2)
        return ex

    monkeypatch.setattr(certify, "exact_grasp_range", exact)
    monkeypatch.setattr(certify, "_witness_cut", lambda req, res, w: ("cut", 1e3))
    req = make_request(BASE, r_min=40.0, r_max=45.0, condition="sound")
    answers = iter([_Answer(*A, 20.0, {"soft_sound": 1.0}), _Answer(*B, 20.0, {"soft_sound": 1.0})])
    res = certify.certified_optimum(req, 0.25, lambda r: next(answers))
    # the sequence the loop must take, written out by hand
    assert calls == [(A, 0.25), (A, 0.1), (B, 0.25), (B, 0.1)]
    assert (res.q1, res.q2) == B
    assert res.certified["pose"] == B and res.certified["tolerance_of_check"] == 0.25
    assert res.certified["tolerance"] == 0.25 and res.exact.pose == B
    assert res.certified["verdict"] == "undecided" and res.feasible is False
