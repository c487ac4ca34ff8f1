"""Restarts of a tree planner: rounds of growing sample budgets on fresh trees.

The run time of RRT on a narrow passage is heavy-tailed (Wedge and Branicky, "On
heavy-tailed runtimes and restarts in rapidly-exploring random trees", AAAI 2008): a run
whose trees have grown into a dead end rarely recovers, and a new run from the roots
is often faster than waiting.  :func:`with_restarts` runs a planner for a budget of
samples, and when that budget ends without a path, runs it again from scratch (the same
roots, the rng's next draws) with :data:`RESTART_GROWTH` times the budget.  Rounds end on
sample counts, never on the clock, so a run replays from its seed.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from urrrt.planning.tree import TreeResult

log = logging.getLogger(__name__)

#: Each round draws this many times the samples of the round before: the total is then
#: at most twice the last round's, and rounds grow without bound, so a run that needs
#: many samples is never cut short for good.
RESTART_GROWTH = 2.0


def with_restarts(
    run: Callable[[int, float, Callable[[dict], None] | None], TreeResult],
    *,
    max_iter: int,
    time_limit_s: float,
    first_round: int,
    progress: Callable[[dict], None] | None = None,
) -> TreeResult:
    """Run ``run(max_iter, time_limit_s, progress)`` of a round until one finds a path.

    Args:
        run: one search from fresh trees with a sample limit, a time limit (s) and a
            progress callback, e.g. :func:`urrrt.planning.rrt_connect.rrt_connect`
            with its other arguments bound.
        max_iter: the samples of all rounds together.
        time_limit_s: the wall-clock limit of all rounds together, s.
        first_round: samples of the first round; 0 runs one round of ``max_iter``.
        progress: called with the planner's progress dicts, their ``iterations``
            counting the samples of the rounds before too.

    Returns:
        The last round's TreeResult, with ``iterations`` counting the samples of every
        round and ``best_distance`` the smallest gap of any round (its ``tree_sizes`` are
        the last round's).
    """
    deadline = time.perf_counter() + time_limit_s
    done, best = 0, float("inf")
    budget = float(first_round) if first_round > 0 else float(max_iter)
    while True:
        res = run(int(min(budget, max_iter - done)), max(deadline - time.perf_counter(), 0.0),
                  _offset(progress, done))
        done += res.iterations
        best = min(best, res.best_distance)
        if res.path is not None or res.failure != "max_iter" or done >= max_iter:
            return TreeResult(res.path, done, res.tree_sizes,
                              0.0 if res.path is not None else best, res.failure)
        log.debug("restart after %d samples (trees %s, best gap %.3f rad)", done,
                  res.tree_sizes, best)
        budget *= RESTART_GROWTH


def _offset(progress: Callable[[dict], None] | None, done: int
            ) -> Callable[[dict], None] | None:
    """``progress`` with ``done`` added to the ``iterations`` it is given (None: None)."""
    if progress is None:
        return None
    report = progress

    def offset(d: dict) -> None:
        report({**d, "iterations": done + d["iterations"]})

    return offset
