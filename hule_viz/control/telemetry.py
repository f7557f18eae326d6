"""Controller trace channels: what each controller records per control step, by name.

Every controller has the same three methods (the session calls them without knowing which
controller it runs):

- ``channels() -> tuple[str, ...]``: the channel names, fixed after construction;
- ``channel_doc() -> dict[str, str]``: unit and meaning of each;
- ``write_channels(out)``: fill ``out[:len(channels())]`` (a slice of the trace's scratch row)
  with this step's values, after :meth:`compute`, without allocating.

The names and docs of the built-in controllers are data of this module (:func:`channel_names`,
:func:`channel_doc`), so a page can describe them without building one; a registered plug-in
(:mod:`hule_viz.control.registry`) declares its channels through the same three methods and
needs no entry here: the session records whatever ``channels()`` names, and
:func:`channel_names` and :func:`channel_doc` give the channels of the last one built in this
process.

VDC records the virtual power flows of Appendix B (docs/theory.md#vdc-frames-and-u-maps;
Zhu, Virtual Decomposition Control, 2010), its link-mass estimates (Lemma 1) and the eq. 20
residual; NABIC its network torque; MFAI its time-delay estimate; the classical impedance and
render controllers have none.

:class:`ChannelWriter` maps a controller's channels onto a fixed column list, so a trace laid
out at construction survives a live controller switch (columns the controller lacks read 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from hule_viz.control.registry import recorded_channels

__all__ = [
    "BUILTIN_CHANNELS",
    "ChannelSource",
    "ChannelWriter",
    "channel_doc",
    "channel_names",
    "controller_channels",
]


@runtime_checkable
class ChannelSource(Protocol):
    """A controller that records trace channels."""

    def channels(self) -> tuple[str, ...]: ...

    def channel_doc(self) -> dict[str, str]: ...

    def write_channels(self, out: np.ndarray) -> None: ...


BUILTIN_CHANNELS = ("vdc", "nabic", "mfai", "impedance", "render")
"""The controllers whose channels this module describes (the others describe their own)."""


def _indexed(prefix: str, n: int) -> tuple[str, ...]:
    return tuple(f"{prefix}_{i}" for i in range(1, n + 1))


def channel_names(controller: str, n: int = 7) -> tuple[str, ...]:
    """The channels of controller ``controller`` on an ``n``-joint arm, in write order: a
    built-in's from this module, a plug-in's as its last instance in this process named them
    (``()`` for a controller without channels, or a plug-in not built yet)."""
    if controller == "vdc":
        return (*_indexed("vpf", n), "vpf_tip", *_indexed("m_hat", n), "imp_res")
    if controller == "nabic":
        return _indexed("nn_tau", n)
    if controller == "mfai":
        return _indexed("H_hat", n)
    if controller in BUILTIN_CHANNELS:
        return ()
    return recorded_channels(controller)[0]


def channel_doc(controller: str, n: int = 7) -> dict[str, str]:
    """``{channel: "[unit] meaning"}`` for :func:`channel_names` (same order)."""
    doc: dict[str, str] = {}
    if controller == "vdc":
        for i in range(1, n + 1):
            doc[f"vpf_{i}"] = (
                f"[W] virtual power flow p_B{i} = (V_r - V)^T (F_r - F) at the cut driving link "
                f"{i} (Appendix B, B.5-B.6): required minus actual twist of link {i} times "
                "required minus actual cut wrench; the actual side is the true chain under the "
                "controller's torque at the sampled state"
            )
        doc["vpf_tip"] = (
            "[W] virtual power flow at the tip frame T_7, p_T7 = (X_r' - X')^T (f_d - f) "
            "(B.8): the only flow that does not cancel along the chain (B.7)"
        )
        for i in range(1, n + 1):
            doc[f"m_hat_{i}"] = (
                f"[kg] natural-adaptation estimate of the mass of link {i} (Lemma 1); the "
                "true masses: controller.true_masses()"
            )
        doc["imp_res"] = (
            "[N] residual of the impedance law eq. 20, |B_d (X_r' - X')| (force part): zero "
            "when the arm moves at the required velocity; 0 during joint regulation"
        )
    elif controller == "nabic":
        for i in range(1, n + 1):
            doc[f"nn_tau_{i}"] = f"[N m] RBF network torque W_hat^T S(q) at joint {i} (learned)"
    elif controller == "mfai":
        for i in range(1, n + 1):
            doc[f"H_hat_{i}"] = f"[N m] time-delay estimate of the unknown dynamics at joint {i}"
    elif controller not in BUILTIN_CHANNELS:
        doc = recorded_channels(controller)[1]
    return doc


def controller_channels(controller: object) -> tuple[str, ...]:
    """``controller.channels()``, or ``()`` for an object without the method (a test double)."""
    fn = getattr(controller, "channels", None)
    return tuple(fn()) if callable(fn) else ()


class ChannelWriter:
    """Writes a controller's channels into a fixed column list ``columns``.

    When the controller's channels are the columns (the usual case), :meth:`write` is the
    controller's ``write_channels`` on the slice itself; otherwise (a controller switched live
    under a trace laid out for another) its values go through a preallocated scratch row to the
    columns of the same name, and the others are 0.
    """

    def __init__(self, columns: Sequence[str], controller: object) -> None:
        self.columns = tuple(columns)
        self.controller = controller
        own = controller_channels(controller)
        self._direct = own == self.columns
        self._scratch = np.zeros(len(own))
        pos = {name: k for k, name in enumerate(own)}
        pairs = [(j, pos[c]) for j, c in enumerate(self.columns) if c in pos]
        self._dst = np.array([j for j, _ in pairs], dtype=np.intp)
        self._src = np.array([k for _, k in pairs], dtype=np.intp)
        self._write = getattr(controller, "write_channels", None) if own else None

    def write(self, out: np.ndarray) -> None:
        """Fill ``out[:len(columns)]``."""
        if self._direct:
            if self._write is not None:
                self._write(out)
            return
        out[: len(self.columns)] = 0.0
        if self._write is not None:
            self._write(self._scratch)
            out[self._dst] = self._scratch[self._src]
