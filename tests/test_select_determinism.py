"""select_pose is a function of its arguments: the same answer in any order and any thread.

Robot code calls it from several threads and in any order; the answer must not
depend on what was asked before (no warm start from an earlier call) nor on the
interleaving of threads. The reference is a fresh single-threaded call per input.
"""

from __future__ import annotations

import random
import threading

import numpy as np
import pytest

from cagegrasp.design.hand import load_design
from cagegrasp.optimize.select import select_pose


def _key(res) -> tuple:
    """Everything the answer says but its wall time (bit-identical floats)."""
    j = res.to_json()
    j.pop("solve_time_s")
    return (j["q1"], j["q2"], j["foam"], tuple(sorted(j["margins"].items())), j["status"],
            j.get("gap"), j["feasible"], j["limiting"])


@pytest.fixture(scope="module")
def inputs():
    rng = np.random.default_rng(11)
    out = []
    for name, lo, hi in (("maeda2012", 38.0, 60.0), ("compact_gripper", 15.0, 30.0)):
        d = load_design(name)
        out += [(d, float(r), False) for r in rng.uniform(lo, hi, 12)]
        out += [(d, float(r), True) for r in rng.uniform(lo, hi, 2)]   # the exact path
    return out


def test_select_pose_does_not_depend_on_call_order(inputs):
    first = [_key(select_pose(d, radius=r, exact=e)) for d, r, e in inputs]
    again = [_key(select_pose(d, radius=r, exact=e)) for d, r, e in reversed(inputs)]
    assert first == list(reversed(again))
    shuffled = list(range(len(inputs)))
    random.Random(5).shuffle(shuffled)
    for i in shuffled:
        d, r, e = inputs[i]
        assert _key(select_pose(d, radius=r, exact=e)) == first[i]


def test_select_pose_is_thread_safe(inputs):
    """8 threads x 100 calls, each compared with the single-threaded answer for its input."""
    ref = [_key(select_pose(d, radius=r, exact=e)) for d, r, e in inputs]
    fast = [i for i, (_, _, e) in enumerate(inputs) if not e]
    exact = [i for i, (_, _, e) in enumerate(inputs) if e]
    bad, errors = [], []

    def work(seed):
        rnd = random.Random(seed)
        try:
            for k in range(100):
                i = rnd.choice(exact) if k % 25 == 0 else rnd.choice(fast)
                d, r, e = inputs[i]
                if _key(select_pose(d, radius=r, exact=e)) != ref[i]:
                    bad.append(i)
        except Exception as exc:  # noqa: BLE001  (reported below, not swallowed)
            errors.append(repr(exc))

    threads = [threading.Thread(target=work, args=(s,)) for s in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert bad == []
