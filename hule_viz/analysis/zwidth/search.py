"""The search of one element value: bracketing and geometric bisection of k_e, both criteria.

For each value the search brackets k_e geometrically (x 2 from ``k_start``, or small steps
around a prediction from the neighbouring value) and bisects (geometric mid-point) until the
bracket [k_ok, k_bad] satisfies k_bad / k_ok - 1 <= ``rel_tol`` (2 %); ``k_max`` is k_ok, the
largest k_e verified passive (``k_max_stable`` likewise for stability). Bisection assumes the
passive set in k_e is an interval [0, k_max]; :mod:`.checks` tests that at a few values.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from .settings import CRITERIA, K_CAP, ZwidthSettings
from .trial import TrialResult

__all__ = ["Searcher", "predict", "round_k"]


@dataclass
class _Bracket:
    lo: float | None = None
    """Largest k_e [N/m] verified ok."""
    hi: float | None = None
    """Smallest k_e [N/m] verified not ok."""
    start: float | None = None
    """First k_e to try [N/m] (the prediction); None until the criterion is activated."""
    step: float = 2.0
    """Current expansion factor while only one side is known (squared after each use)."""
    expand_k: float | None = None
    """The expansion k_e [N/m] this criterion asked for last (its result squares ``step``)."""


@dataclass(frozen=True)
class _Verdict:
    """A hypothetical verdict at k_e [N/m] on both criteria (for :meth:`Searcher.lookahead`)."""

    k_e: float
    ok: bool

    @property
    def passive(self) -> bool:
        return self.ok

    @property
    def stable(self) -> bool:
        return self.ok


def round_k(k: float) -> float:
    """k_e rounded to 6 significant digits: readable, and identical in every process."""
    return float(f"{k:.6g}")


class Searcher:
    """Bracketing + geometric bisection of k_e for one element value, both criteria at once.

    Each criterion keeps a bracket [lo, hi] (largest k_e verified ok, smallest verified not ok)
    and asks for the next k_e: its start (a prediction from the neighbouring value, or
    ``k_start``), then expansions by a factor that squares at each step while only one side is
    known (x 1.04, 1.08, 1.17, ... after a prediction; x 2, 4, 16 from ``k_start``), then
    geometric bisection until hi / lo - 1 <= rel_tol. A trial narrows the bracket of each
    criterion that asked for its k_e (one trial serves both when they ask for the same k_e),
    never that of a criterion that did not: the k_e sequence of a criterion then depends only
    on its own verdicts and its start, never on which trials finished first, so sweeps are
    identical whatever the number of workers and the machine's load.
    """

    PREDICTED_STEP = 1.04

    LOOKAHEAD_OK_FIRST = True
    """:meth:`lookahead` lists the k_e after an ok verdict before the one after a failed one
    (False: the other way round, for the comparison of ``benchmarks/zwidth.py --simulate``)."""

    def __init__(self, element: str, value: float, s: ZwidthSettings) -> None:
        self.element = element
        self.value = value
        self.s = s
        self.trials: dict[float, TrialResult] = {}
        """k_e -> this value's trial result (verdicts of several runs at one k_e merged)."""
        self.brackets = {c: _Bracket() for c in CRITERIA}
        self._asked: dict[str, set[float]] = {c: set() for c in CRITERIA}
        """k_e each criterion asked for: only those narrow its bracket."""

    def activate(self, c: str, prediction: float | None) -> None:
        """Let criterion ``c`` start, at ``prediction`` [N/m] (None: ``k_start``, step x 2)."""
        b = self.brackets[c]
        if b.start is not None:
            return
        if prediction is None:
            b.start, b.step = self.s.k_start, 2.0
        else:
            b.start = min(max(prediction, self.s.k_floor), K_CAP)
            b.step = self.PREDICTED_STEP

    def active(self, c: str) -> bool:
        return self.brackets[c].start is not None

    def done_c(self, c: str) -> bool:
        b, s = self.brackets[c], self.s
        if b.lo is not None and b.lo >= K_CAP:
            return True
        if b.hi is not None and b.hi <= s.k_floor:
            return True
        return b.lo is not None and b.hi is not None and b.hi / b.lo - 1.0 <= s.rel_tol

    @property
    def done(self) -> bool:
        return all(self.done_c(c) for c in self.s.criteria)

    def _next(self, c: str) -> float | None:
        b, s = self.brackets[c], self.s
        if self.done_c(c) or b.start is None:
            return None
        if b.lo is not None and b.hi is not None:
            return round_k(math.sqrt(b.lo * b.hi))
        if b.lo is None and b.hi is None:
            return round_k(b.start)
        if b.hi is None:
            assert b.lo is not None
            k = max(b.lo * b.step, b.start) if b.start > b.lo else b.lo * b.step
            b.expand_k = round_k(min(k, K_CAP))
        else:
            k = min(b.hi / b.step, b.start) if b.start < b.hi else b.hi / b.step
            b.expand_k = round_k(max(k, s.k_floor))
        return b.expand_k

    def requests(self) -> dict[float, frozenset[str]]:
        """k_e [N/m] -> the criteria that need a verdict there now."""
        out: dict[float, set[str]] = {}
        for c in self.s.criteria:
            while True:
                k = self._next(c)
                if k is None:
                    break
                self._asked[c].add(k)
                have = self.trials.get(k)
                if have is not None and getattr(have, c) is not None:
                    self._apply(c, have)  # another criterion's trial already answers it
                    continue
                out.setdefault(k, set()).add(c)
                break
        return {k: frozenset(v) for k, v in out.items()}

    def lookahead(self, c: str, k: float, depth: int = 1) -> list[float]:
        """The k_e [N/m] criterion ``c`` asks for next after either verdict at ``k`` (its
        request now), ``depth`` levels deep: trials worth running before the verdict is known.

        In the order worth running them: level by level, and in each level the k_e after an ok
        verdict first. A search goes up from its start (``k_start``, or the prediction from the
        previous value) while its verdicts are ok, so there the ok branch is the likely one; in
        its bisection either is (the geometric mid-point). A pool with one worker to spare runs
        the first; in the simulation of the page's mass map (``python benchmarks/zwidth.py
        --simulate``) this order completes it in 63 trial times instead of 72 (the failed
        verdict's first, :attr:`LOOKAHEAD_OK_FIRST` False). Computed on copies; this searcher is
        not changed. Running them changes nothing but the time: a criterion still learns only
        from the k_e it asks for.
        """
        out: list[float] = []
        level: list[tuple[Searcher, float]] = [(self, k)]
        for _ in range(max(0, depth)):
            below: list[tuple[Searcher, float]] = []
            for x, k1 in level:
                for ok in (True, False) if self.LOOKAHEAD_OK_FIRST else (False, True):
                    y = x._fork()
                    y._asked[c].add(k1)
                    y._apply(c, _Verdict(k1, ok))
                    k2 = y._next(c)
                    if k2 is None or k2 == k1:
                        continue
                    below.append((y, k2))
                    if k2 not in out:
                        out.append(k2)
            level = below
        return out

    def _fork(self) -> Searcher:
        y = Searcher.__new__(Searcher)
        y.element, y.value, y.s = self.element, self.value, self.s
        y.trials = self.trials  # read only in _apply and _next
        y.brackets = {c: dataclasses.replace(b) for c, b in self.brackets.items()}
        y._asked = {c: set(v) for c, v in self._asked.items()}
        return y

    def tell(self, r: TrialResult) -> None:
        """Record a trial; it narrows the bracket of each criterion that asked for its k_e.

        A criterion learns only from the k_e it asked for itself, never from a trial another
        criterion happened to have finished by then: its sequence of k_e (and so its result,
        and the next value's prediction) does not depend on the order in which trials finish.
        """
        old = self.trials.get(r.k_e)
        if old is not None:  # merge the verdicts of another run at the same k_e
            r = dataclasses.replace(r)
            for c in CRITERIA:
                if getattr(r, c) is None:
                    setattr(r, c, getattr(old, c))
            r.extra = {**old.extra, **r.extra}
        self.trials[r.k_e] = r
        for c in CRITERIA:
            if r.k_e in self._asked[c] and getattr(r, c) is not None:
                self._apply(c, r)

    def _apply(self, c: str, r: TrialResult | _Verdict) -> None:
        """Narrow criterion ``c``'s bracket with verdict ``r`` (idempotent)."""
        ok = getattr(r, c)
        b = self.brackets[c]
        expanding = b.lo is None or b.hi is None
        if ok:
            if (b.lo is None or r.k_e > b.lo) and (b.hi is None or r.k_e < b.hi):
                b.lo = r.k_e
        elif (b.hi is None or r.k_e < b.hi) and (b.lo is None or r.k_e > b.lo):
            b.hi = r.k_e
        if expanding and r.k_e == b.expand_k:
            b.step = b.step * b.step
            b.expand_k = None

    def remaining_estimate(self, criteria: tuple[str, ...] | None = None) -> int:
        """Trials still expected (for the progress bar), of ``criteria`` (None: all)."""
        n = 0
        tol = math.log1p(self.s.rel_tol)
        for c in self.s.criteria if criteria is None else criteria:
            if self.done_c(c):
                continue
            b = self.brackets[c]
            if b.lo is None or b.hi is None:
                n += 2 + math.ceil(math.log2(max(math.log(b.step), tol) / tol))
            else:
                n += max(1, math.ceil(math.log2(math.log(max(b.hi / b.lo, 1.0001)) / tol)))
        return n

    def anomalies(self, c: str) -> list[float]:
        """k_e of this value's trials whose verdict on ``c`` contradicts the final bracket
        (ok above its hi, or not ok below its lo): the passive set is not an interval there."""
        b = self.brackets[c]
        out = []
        for k, r in self.trials.items():
            ok = getattr(r, c)
            if ok is None:
                continue
            if (ok and b.hi is not None and k > b.hi) or (not ok and b.lo is not None and k < b.lo):
                out.append(k)
        return sorted(out)

    def k_of(self, c: str) -> float:
        """The criterion's result: the largest k_e [N/m] verified ok (0 if none)."""
        lo = self.brackets[c].lo
        return 0.0 if lo is None else lo

    def result(self) -> dict[str, Any]:
        """The point of the ``--json`` output for this value."""
        out: dict[str, Any] = {"value": self.value}
        for c, key in (("passive", "k_max"), ("stable", "k_max_stable")):
            b = self.brackets[c]
            if c not in self.s.criteria:
                out[key] = None
                out[f"{key}_bracket"] = [None, None]
                continue
            out[key] = self.k_of(c)
            out[f"{key}_bracket"] = [self.k_of(c), b.hi]
            anomalies = self.anomalies(c)
            if anomalies:
                out[f"{key}_anomalies"] = anomalies
        out["capped"] = any((out[k] or 0.0) >= K_CAP for k in ("k_max", "k_max_stable"))
        out["trials"] = len(self.trials)
        return out


def predict(history: list[float]) -> float | None:
    """Next k_max [N/m] of a chain from its previous results: log-linear extrapolation of the
    last two (ratio clipped to [1/2, 2]), the last one if only one is known or one is 0."""
    if not history:
        return None
    last = history[-1]
    if last <= 0.0:
        return 0.0
    if len(history) >= 2 and history[-2] > 0.0:
        return last * min(max(last / history[-2], 0.5), 2.0)
    return last
