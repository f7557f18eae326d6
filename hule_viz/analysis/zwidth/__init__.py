"""Z-width sweeps: the largest wall stiffness k_e rendered passively per damping-element value.

The paper's Fig. 4a (Sec. V-VI): for virtual damping b_e = 0..60 Ns/m (step 5) and varying
virtual mass m_d = 0..1.68 kg (step 0.14), the largest k_e [N/m] the HULE renders passively
(min_t E_c >= -eps, eq. 27) and stably in the Z-width trial, with K_d = 100 diag(2,2,1,1,1,1),
B_d = 40 I, t_f = 5 s. The protocol, the commands and measured figures: ``docs/zwidth.md``.

Modules: :mod:`.settings` (grids, search settings), :mod:`.trial` (one trial and its
verdicts), :mod:`.search` (bracketing and bisection per value), :mod:`.executor` (where trials
run), :mod:`.scheduler` (the sweep's event loop), :mod:`.checks` (interval checks),
:mod:`.eps` (tolerance study), :mod:`.cache`, :mod:`.report` (JSON, CSV, table, figure),
:mod:`.sweep` (:func:`run_zwidth`, the entry point; :func:`run_zwidth_many` for several
elements in one sweep).
"""

from __future__ import annotations

from .cache import (
    bundled_dir,
    cache_dir,
    cache_load,
    cache_path,
    cache_store,
    code_hash,
    load_zwidth_curve,
    params_key,
)
from .checks import check_interval
from .eps import eps_sensitivity
from .executor import Executor, LocalExecutor
from .report import format_result, write_outputs
from .scheduler import SweepCancelled, run_sweeps
from .search import Searcher, predict
from .settings import (
    CRITERIA,
    ELEMENT_PARAM,
    K_CAP,
    MAP_CRITERIA,
    PAPER_VALUES,
    SEARCH_VERSION,
    ZwidthSettings,
    default_controller,
    parse_values,
)
from .sweep import run_zwidth, run_zwidth_many, run_zwidth_session, settings_for_session
from .trial import TrialResult, precontact_session, run_trial

__all__ = [
    "CRITERIA",
    "ELEMENT_PARAM",
    "K_CAP",
    "MAP_CRITERIA",
    "PAPER_VALUES",
    "SEARCH_VERSION",
    "Executor",
    "LocalExecutor",
    "Searcher",
    "SweepCancelled",
    "TrialResult",
    "ZwidthSettings",
    "bundled_dir",
    "cache_dir",
    "cache_load",
    "cache_path",
    "cache_store",
    "check_interval",
    "code_hash",
    "default_controller",
    "eps_sensitivity",
    "format_result",
    "load_zwidth_curve",
    "params_key",
    "parse_values",
    "precontact_session",
    "predict",
    "run_sweeps",
    "run_trial",
    "run_zwidth",
    "run_zwidth_many",
    "run_zwidth_session",
    "settings_for_session",
    "write_outputs",
]
