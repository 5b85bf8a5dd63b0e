"""How a distributed sweep cuts its cases into tasks (:func:`cagegrasp.studies.sweep.task_spans`).

The rules, from the function's docstring: the spans partition the cases in order;
a task holds whole classes unless a class has more than ``MAX_TASK_CASES`` cases;
a task has at least ``n // (workers * TASKS_PER_WORKER)`` cases, raised to
``MIN_TASK_CASES`` while every worker keeps ``MIN_TASKS_PER_WORKER`` tasks (but the
last), and at most ``MAX_TASK_CASES``.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from cagegrasp.studies.sweep import (
    MAX_TASK_CASES,
    MIN_TASK_CASES,
    MIN_TASKS_PER_WORKER,
    TASKS_PER_WORKER,
    task_spans,
)


def test_a_worked_example():
    # 79 cases, 2 workers: 79 // 64 = 1, raised to min(6, 79 // 16 = 4) = 4 cases. Class 0
    # (5 cases) is a task; class 1 (3) is below 4, so its task runs on into class 2 (70
    # cases) up to the cap of 64; the rest of class 2 (9 cases from 69) is a task, and class 3
    assert (TASKS_PER_WORKER, MIN_TASKS_PER_WORKER, MIN_TASK_CASES) == (32, 8, 6)
    classes = [0] * 5 + [1] * 3 + [2] * 70 + [3]
    assert task_spans(classes, 2) == [(0, 5), (5, 69), (69, 78), (78, 79)]
    # 100 classes of one case: min(6, 100 // 16 = 6) = 6: 16 tasks of 6 and one of 4;
    # 400: 400 // 64 = 6 cases, 67 tasks; 8 cases: 8 // 16 = 0, one each
    assert task_spans(list(range(100)), 2) == [(i, min(i + 6, 100)) for i in range(0, 100, 6)]
    assert len(task_spans(list(range(400)), 2)) == 67
    assert task_spans(list(range(8)), 2) == [(i, i + 1) for i in range(8)]
    # 10,000: 64-case tasks (the cap), 157 of them
    big = task_spans(list(range(10_000)), 2)
    assert len(big) == 157 and big[0] == (0, 64) and big[-1] == (9984, 10_000)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 90), min_size=1, max_size=40), st.integers(1, 8))
def test_the_spans_partition_and_keep_classes_whole(sizes, workers):
    classes = [k for k, n in enumerate(sizes) for _ in range(n)]
    spans = task_spans(classes, workers)
    n = len(classes)
    assert spans[0][0] == 0 and spans[-1][1] == n
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
    target = max(1, min(MAX_TASK_CASES, max(n // (workers * TASKS_PER_WORKER),
                                            min(MIN_TASK_CASES, n // (workers * MIN_TASKS_PER_WORKER)))))
    for a, b in spans:
        assert 1 <= b - a <= MAX_TASK_CASES
        if b < n and b - a < MAX_TASK_CASES:   # a cut that is not the cap: between classes
            assert classes[b] != classes[b - 1]
            assert b - a >= target
