"""The search of one element value: both criteria's brackets of k_e, narrowed by every trial.

For each value the search keeps, per criterion (passive: the E_c test, eq. 27; stable), a
bracket [lo, hi] of k_e [N/m]: lo the largest k_e verified ok, hi the smallest verified not ok.
It ends when hi / lo - 1 <= ``rel_tol`` (2 %); ``k_max`` is lo (``k_max_stable`` likewise).
Bisection assumes the ok set in k_e is an interval [0, k_max]; :mod:`.checks` tests that at a
few values, and :meth:`Searcher.anomalies` lists this value's trials that contradict a bracket.

How the trials are chosen (``docs/zwidth.md``, "The search"):

- every trial of the value narrows both brackets (a hule7 trial gives both verdicts);
- the trials go in rounds: a round asks one k_e per open criterion, or one k_e for both where
  they ask the same, or where both brackets are closed and overlap (a point inside both); the
  brackets are narrowed once the whole round is in, in the order of k_e, so the k_e asked
  never depend on which trial finished first;
- a criterion starts from a prediction (:func:`predict`, from the previous values of its chain),
  half a resolution step above it, and steps by the resolution (1 + rel_tol) while its chain's
  last prediction was that good, by 4 % otherwise (:func:`predicted_step`); the step squares at
  each expansion, away from the start's verdict, and the bisection begins where its own
  expansion meets the other verdict; with no prediction it starts at ``k_start`` and doubles.
  Where the previous value's two limits coincided, both criteria start from one prediction
  (their trials are then shared);
- coarse to fine: a search can stop at a coarser resolution (``tol``) and be refined later
  (:meth:`Searcher.refine`): its bracket is kept, the bisection goes on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from .settings import CRITERIA, K_CAP, ZwidthSettings
from .trial import TrialResult, delivers

__all__ = ["PREDICTED_STEP", "SHRINK", "Searcher", "predict", "predicted_step", "round_k"]


@dataclass
class _Bracket:
    lo: float | None = None
    """Largest k_e [N/m] verified ok."""
    hi: float | None = None
    """Smallest k_e [N/m] verified not ok."""
    start: float | None = None
    """First k_e to try [N/m]; None until the criterion is activated."""
    step: float = 2.0
    """Current expansion factor while only one side is known (squared after each use)."""
    expand_k: float | None = None
    """The expansion k_e [N/m] this criterion asked for last (its result squares ``step``)."""
    predicted: float | None = None
    """The prediction [N/m] the criterion started from (None: ``k_start``)."""
    direction: int | None = None
    """+1 expanding up from lo, -1 down from hi (its start's verdict), 0 bisecting (its own
    expansion met the other verdict), None before its start's verdict."""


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


SHRINK = 0.999
"""A resolution step is (1 + rel_tol x SHRINK): two trials one step apart satisfy the bracket
test hi / lo - 1 <= rel_tol after rounding to 6 digits."""


class Searcher:
    """Both criteria's brackets of one element value, narrowed by every trial, in rounds.

    Protocol: :meth:`activate` each criterion (a prediction or None), then repeatedly
    :meth:`requests` (k_e -> the criteria that ask it) and :meth:`tell` the results, until
    :attr:`done`. The k_e asked depend only on the verdicts (not on the order trials finish):
    a round's results narrow the brackets together, in the order of k_e.
    """

    LOOKAHEAD_OK_FIRST = True
    """:meth:`lookahead` lists the k_e after an ok verdict before the one after a failed one."""

    def __init__(self, element: str, value: float, s: ZwidthSettings) -> None:
        self.element = element
        self.value = value
        self.s = s
        self.tol = max(s.rel_tol, s.coarse)
        """The resolution this search stops at now [-] (``coarse`` first, then ``rel_tol``)."""
        self.trials: dict[float, TrialResult] = {}
        """k_e -> this value's trial result (verdicts of several runs at one k_e merged)."""
        self.brackets = {c: _Bracket() for c in CRITERIA}
        self._round: dict[float, frozenset[str]] = {}
        """The round in flight: k_e -> the criteria that asked it."""
        self.given: dict[float, frozenset[str]] = {}
        """k_e -> the verdicts its trials were asked for (:func:`.trial.delivers`): the ones
        this search uses (another run at that k_e, a look-ahead's, may have added others)."""

    # ----------------------------------------------------------------- activation
    def activate(self, c: str, prediction: float | None, step: float | None = None) -> None:
        """Let criterion ``c`` start from ``prediction`` [N/m] (None: ``k_start``, doubling),
        stepping by ``step`` (None: one resolution step, 1 + rel_tol)."""
        b = self.brackets[c]
        if b.start is not None:
            return
        if prediction is None:
            b.start, b.step = self.s.k_start, 2.0
            return
        fine = 1.0 + self.s.rel_tol * SHRINK
        b.predicted = prediction
        # half a step above the prediction (a k_max is its bracket's lower end); at the floor
        # when the prediction is 0 (one trial there settles it)
        k = prediction * math.sqrt(fine) if prediction > self.s.k_floor else self.s.k_floor
        b.start = min(k, K_CAP)
        b.step = max(fine, min(step or fine, 2.0))

    def active(self, c: str) -> bool:
        return self.brackets[c].start is not None

    def refine(self, tol: float | None = None) -> None:
        """Go on to resolution ``tol`` [-] (None: ``rel_tol``); the brackets are kept."""
        self.tol = self.s.rel_tol if tol is None else max(tol, self.s.rel_tol)

    def prediction_error(self, c: str) -> float | None:
        """k_max / prediction of criterion ``c`` (None: no prediction, or k_max 0)."""
        b = self.brackets[c]
        k = self.k_of(c)
        if b.predicted is None or b.predicted <= 0.0 or k <= 0.0:
            return None
        return k / b.predicted

    # ----------------------------------------------------------------- state
    def done_c(self, c: str, tol: float | None = None) -> bool:
        b = self.brackets[c]
        tol = self.tol if tol is None else tol
        if b.lo is not None and b.lo >= K_CAP:
            return True
        if b.hi is not None and b.hi <= self.s.k_floor:
            return True
        return b.lo is not None and b.hi is not None and b.hi / b.lo - 1.0 <= tol

    @property
    def done(self) -> bool:
        return all(self.done_c(c) for c in self.s.criteria)

    @property
    def final(self) -> bool:
        """Done at the final resolution ``rel_tol``."""
        return all(self.done_c(c, self.s.rel_tol) for c in self.s.criteria)

    # ----------------------------------------------------------------- choosing k_e
    def _next(self, c: str) -> float | None:
        """The k_e criterion ``c`` asks next: its start; then the expansion away from its
        start's verdict (x step up from lo after ok, / step down from hi after not ok) while
        it stays inside the bracket (another criterion's trials may have closed it far away);
        then the geometric mid-point."""
        b, s = self.brackets[c], self.s
        if self.done_c(c) or b.start is None:
            return None
        if b.direction is None:
            if (b.lo is None and b.hi is None) or round_k(b.start) not in self.trials:
                return round_k(b.start)
            b.direction = 1 if b.hi is None else -1 if b.lo is None else 0
        if b.lo is None:  # only a failed verdict yet: down from hi
            b.direction = -1
        elif b.hi is None:  # only ok verdicts yet: up from lo
            b.direction = 1
        if b.direction > 0:
            assert b.lo is not None
            k = max(b.lo * b.step, b.start) if b.start > b.lo else b.lo * b.step
            k = round_k(min(k, K_CAP))
            if b.hi is None or k < b.hi / (1.0 + self.tol * SHRINK) ** 0.5:
                b.expand_k = k
                return k
        elif b.direction < 0:
            assert b.hi is not None
            k = min(b.hi / b.step, b.start) if b.start < b.hi else b.hi / b.step
            k = round_k(max(k, s.k_floor))
            if b.lo is None or k > b.lo * (1.0 + self.tol * SHRINK) ** 0.5:
                b.expand_k = k
                return k
        b.direction = 0
        assert b.lo is not None and b.hi is not None
        return round_k(math.sqrt(b.lo * b.hi))

    def _shared(self, open_: list[str]) -> float | None:
        """One k_e inside both closed brackets (their overlap's geometric middle), if it sits in
        the middle half of each; None otherwise."""
        if len(open_) != 2:
            return None
        bs = [self.brackets[c] for c in open_]
        if any(b.lo is None or b.hi is None for b in bs):
            return None
        lo = max(b.lo for b in bs)  # type: ignore[type-var]
        hi = min(b.hi for b in bs)  # type: ignore[type-var]
        if hi / lo - 1.0 <= self.tol:
            return None
        k = math.sqrt(lo * hi)
        for b in bs:
            assert b.lo is not None and b.hi is not None
            f = math.log(k / b.lo) / math.log(b.hi / b.lo)
            if not 0.25 <= f <= 0.75:
                return None
        return round_k(k)

    def _new_round(self) -> dict[float, frozenset[str]]:
        open_ = [c for c in self.s.criteria if not self.done_c(c) and self.active(c)]
        shared = self._shared(open_)
        if shared is not None:
            return {shared: frozenset(open_)}
        out: dict[float, set[str]] = {}
        for c in open_:
            k = self._next(c)
            if k is not None:
                out.setdefault(k, set()).add(c)
        return {k: frozenset(v) for k, v in out.items()}

    def _answers(self, k: float, need: frozenset[str]) -> bool:
        have = self.trials.get(k)
        return have is not None and all(getattr(have, c) is not None for c in need)

    def _close_round(self) -> None:
        """Narrow both brackets with the round's trials, in the order of k_e: each with the
        verdicts a trial asked for them gives (:func:`.trial.delivers`: both on the hule7), not
        with one another run happened to add (a look-ahead's, on the paddle)."""
        for k in sorted(self._round):
            r = self.trials[k]
            self.given[k] = self.given.get(k, frozenset()) | delivers(self.s, self._round[k])
            for c in sorted(self.given[k]):
                if getattr(r, c) is not None:
                    self._apply(c, r)
        self._round = {}

    def verdict(self, k: float, c: str) -> bool | None:
        """This search's verdict on ``c`` at ``k`` [N/m] (None: not asked for)."""
        r = self.trials.get(k)
        if r is None or c not in self.given.get(k, frozenset()):
            return None
        v = getattr(r, c)
        return None if v is None else bool(v)

    def requests(self) -> dict[float, frozenset[str]]:
        """k_e [N/m] -> the criteria that need a verdict there now (the round in flight)."""
        while True:
            if self._round:
                missing = {k: n for k, n in self._round.items() if not self._answers(k, n)}
                if missing:
                    return missing
                self._close_round()
            self._round = self._new_round()
            if not self._round:
                return {}

    def lookahead(self, c: str, k: float, depth: int = 1) -> list[float]:
        """The k_e [N/m] asked next after either verdict at ``k`` (the round's one k_e),
        ``depth`` levels deep: trials worth running before the verdict is known.

        Only for a round of one trial (a round of two already keeps two workers busy), in the
        order worth running them: level by level, the k_e after an ok verdict first. Computed
        on copies; this searcher is not changed. Running them changes nothing but the time.
        """
        if len(self._round) != 1 or k not in self._round:
            return []
        out: list[float] = []
        level: list[tuple[Searcher, float]] = [(self, k)]
        for _ in range(max(0, depth)):
            below: list[tuple[Searcher, float]] = []
            for x, k1 in level:
                for ok in (True, False) if self.LOOKAHEAD_OK_FIRST else (False, True):
                    y = x._fork()
                    for cc in y._round.get(k1, frozenset((c,))):
                        y._apply(cc, _Verdict(k1, ok))
                    y._round = {}
                    nxt = y._new_round()
                    if len(nxt) != 1:
                        continue
                    (k2,) = nxt
                    if k2 == k1:
                        continue
                    y._round = nxt
                    below.append((y, k2))
                    if k2 not in out:
                        out.append(k2)
            level = below
        return out

    def _fork(self) -> Searcher:
        y = Searcher.__new__(Searcher)
        y.element, y.value, y.s, y.tol = self.element, self.value, self.s, self.tol
        y.trials = self.trials  # read only
        y.given = self.given
        y.brackets = {c: dataclasses.replace(b) for c, b in self.brackets.items()}
        y._round = dict(self._round)
        return y

    # ----------------------------------------------------------------- results
    def tell(self, r: TrialResult) -> None:
        """Record a trial of this value (verdicts of several runs at one k_e merged); the
        brackets move when its round is complete."""
        old = self.trials.get(r.k_e)
        if old is not None:
            r = dataclasses.replace(r)
            for c in CRITERIA:
                if getattr(r, c) is None:
                    setattr(r, c, getattr(old, c))
            r.extra = {**old.extra, **r.extra}
        self.trials[r.k_e] = r
        if self._round and all(self._answers(k, n) for k, n in self._round.items()):
            self._close_round()

    def _apply(self, c: str, r: TrialResult | _Verdict) -> None:
        """Narrow criterion ``c``'s bracket with verdict ``r`` (idempotent); a verdict outside
        the bracket that contradicts it is left to :meth:`anomalies`."""
        ok = getattr(r, c)
        b = self.brackets[c]
        if ok:
            if (b.lo is None or r.k_e > b.lo) and (b.hi is None or r.k_e < b.hi):
                b.lo = r.k_e
        elif (b.hi is None or r.k_e < b.hi) and (b.lo is None or r.k_e > b.lo):
            b.hi = r.k_e
        if b.direction is None and b.start is not None and r.k_e == round_k(b.start):
            b.direction = 1 if ok else -1  # its start's verdict: expand away from it
        elif r.k_e == b.expand_k and b.direction is not None:
            b.expand_k = None
            if (b.direction > 0) == bool(ok):  # the expansion goes on, a step further
                b.step = b.step * b.step
            else:  # its own expansion met the other verdict: bisect from here
                b.direction = 0

    def remaining_estimate(self, criteria: tuple[str, ...] | None = None) -> int:
        """Trials still expected (for the progress bar), of ``criteria`` (None: all)."""
        n = 0
        tol = math.log1p(self.s.rel_tol)
        for c in self.s.criteria if criteria is None else criteria:
            if self.done_c(c, self.s.rel_tol):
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
        for k in self.trials:
            ok = self.verdict(k, c)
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
        """The point of the ``--json`` output for this value (``resolution``: the resolution
        its brackets were searched to)."""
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
        if self.tol > self.s.rel_tol:
            out["resolution"] = self.tol
        return out


def predict(history: list[float]) -> float | None:
    """Next k_max [N/m] of a chain from its previous results: log-linear extrapolation of the
    last two (ratio clipped to [1/2, 2]); the last one if only one is known or one is 0, or
    where the chain does not trend (its last two steps turn, or the last changed by less than
    5 %: extrapolating a flat chain's jitter doubles it)."""
    if not history:
        return None
    last = history[-1]
    if last <= 0.0:
        return 0.0
    if len(history) >= 3 and min(history[-3:]) > 0.0:
        d1 = math.log(history[-2] / history[-3])
        d2 = math.log(last / history[-2])
        if d1 * d2 < 0.0 or abs(d2) < math.log(1.05):
            return last
    if len(history) >= 2 and history[-2] > 0.0:
        return last * min(max(last / history[-2], 0.5), 2.0)
    return last


PREDICTED_STEP = 1.04
"""First expansion step after a prediction whose chain's last prediction missed [-]."""


def predicted_step(errors: list[float | None], rel_tol: float) -> float:
    """The first expansion step [-] after a prediction: one resolution step (1 + rel_tol)
    while the chain's last prediction was within it, :data:`PREDICTED_STEP` otherwise;
    ``errors``: the chain's k_max / prediction ratios so far (None: no prediction)."""
    fine = 1.0 + rel_tol * SHRINK
    last = next((e for e in reversed(errors) if e is not None), None)
    if last is None:
        return fine
    return fine if max(last, 1.0 / last) <= fine else max(PREDICTED_STEP, fine)
