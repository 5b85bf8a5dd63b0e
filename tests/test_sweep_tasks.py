"""How a distributed sweep cuts its cases into tasks (:func:`cagegrasp.studies.sweep.task_spans`).

The rules, from the function's docstring: the spans partition the cases in order;
a task holds whole classes unless a class has more than ``MAX_TASK_CASES`` cases;
a task has at least ``n // (workers * TASKS_PER_WORKER)`` cases (but the last), and
at most ``MAX_TASK_CASES``.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from cagegrasp.studies.sweep import MAX_TASK_CASES, TASKS_PER_WORKER, task_spans


def test_a_worked_example():
    # 79 cases, 2 workers, 8 tasks per worker: target 79 // 16 = 4 cases. Class 0 (5 cases)
    # is a task; class 1 (3) is below the target, so its task runs on into class 2 (70 cases)
    # until the cap of 64; the rest of class 2 (9 cases from 69) is a task, and class 3
    assert TASKS_PER_WORKER == 8
    classes = [0] * 5 + [1] * 3 + [2] * 70 + [3]
    assert task_spans(classes, 2) == [(0, 5), (5, 69), (69, 78), (78, 79)]
    # 100 classes of one case: target 100 // 16 = 6, so 16 tasks of 6 and one of 4;
    # 10,000: 64-case tasks (the cap), 157 of them
    assert task_spans(list(range(100)), 2) == [(i, min(i + 6, 100)) for i in range(0, 100, 6)]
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
    target = max(1, min(MAX_TASK_CASES, n // (workers * TASKS_PER_WORKER)))
    for a, b in spans:
        assert 1 <= b - a <= MAX_TASK_CASES
        if b < n and b - a < MAX_TASK_CASES:   # a cut that is not the cap: between classes
            assert classes[b] != classes[b - 1]
            assert b - a >= target
