"""The page's status readout: the light (which energy it judges, a safety cut, a divergence),
times, lateness, force and both wall energies.

The light is the status dict's ``light`` entry (:func:`hule_viz.session.session_status`): its
state ("passive", "active", "cut", "diverged"), the energy it judges ("measured": eq. 27 on the
encoder-side penetration and the commanded force, what the device itself can compute; "port":
eq. 27 on the true handle motion, a simulation-only view) and the one sentence the page shows.
A status without one (an older session) gets the same entry from its other keys
(:func:`light_of`), judging the port energy E_c.
"""

from __future__ import annotations

import html
from typing import Any

__all__ = [
    "ENERGY_NAMES",
    "LIGHT_COLOURS",
    "LIGHT_WORDS",
    "judged_passive",
    "light_of",
    "status_html",
]

LIGHT_COLOURS = {"passive": "#2ca02c", "active": "#d62728", "cut": "#e65100", "diverged": "#b71c1c"}
"""The light's colour per state."""

LIGHT_WORDS = {"passive": "passive", "active": "ACTIVE", "cut": "SAFETY CUT",
               "diverged": "DIVERGED"}  # fmt: skip
"""The light's headline per state."""

ENERGY_NAMES = {
    "measured": "the measured energy E_meas (encoder penetration and commanded force: what the "
    "device sees)",
    "port": "the port energy E_c (true handle motion: simulation only)",
}
"""What the readout says the light judges, per energy."""


def _mj(x: Any) -> str:
    return f"{float(x) * 1e3:.1f} mJ"


def light_of(st: dict[str, Any]) -> dict[str, str]:
    """The light of status ``st``: its ``light`` entry, else one made from its keys
    (``diverged``, ``reason``, ``safety_cut``, ``passive`` / ``passive_measured``, ``E_min`` /
    ``E_meas_min``): {"state", "energy", "text"}."""
    light = st.get("light")
    if isinstance(light, dict) and light.get("state") in LIGHT_COLOURS:
        energy = str(light.get("energy", "port"))
        return {"state": str(light["state"]), "energy": energy, "text": str(light.get("text", ""))}
    measured = "passive_measured" in st and "E_meas_min" in st
    energy = "measured" if measured else "port"
    cut = st.get("safety_cut")
    if st.get("diverged"):
        return {"state": "diverged", "energy": energy, "text": f"diverged: {st.get('reason')}"}
    if isinstance(cut, dict):
        return {
            "state": "cut", "energy": energy,
            "text": f"safety cut at t = {float(cut['t']):.2f} s: {cut['reason']}",
        }  # fmt: skip
    passive = bool(st["passive_measured"] if measured else st["passive"])
    e_min = float(st["E_meas_min"] if measured else st["E_min"])
    name = "measured" if measured else "port"
    if passive:
        text = f"passive: the {name} energy stays above -eps (min {_mj(e_min)})"
        return {"state": "passive", "energy": energy, "text": text}
    text = f"active: the {name} energy went to {_mj(e_min)}"
    return {"state": "active", "energy": energy, "text": text}


def judged_passive(st: dict[str, Any]) -> bool:
    """The passivity verdict of the energy the light judges (True before any energy left)."""
    if light_of(st)["energy"] == "measured" and "passive_measured" in st:
        return bool(st["passive_measured"])
    return bool(st["passive"])


def _energy_row(st: dict[str, Any]) -> str:
    rows = []
    if "E_meas" in st:
        eps = st.get("eps_meas", st["eps"])
        rows.append(
            f"E_meas <b>{st['E_meas'] * 1e3:8.3f} mJ</b> (measured; min "
            f"{st.get('E_meas_min', st['E_meas']) * 1e3:.3f} mJ, eps {eps * 1e3:.3f} mJ)"
        )
    rows.append(
        f"E_c <b>{st['E_c'] * 1e3:8.3f} mJ</b> (port; min {st['E_min'] * 1e3:.3f} mJ, "
        f"eps {st['eps'] * 1e3:.3f} mJ)"
    )
    return "<br>".join(rows)


def status_html(st: dict[str, Any]) -> str:
    """The readouts of :meth:`LiveRuntime.state` as HTML: the light and what it judges, times,
    lateness, force, both energies, and a box for a safety cut or a divergence."""
    light = light_of(st)
    colour = LIGHT_COLOURS[light["state"]]
    contact = "in contact" if st["in_contact"] else "free"
    state = "paused" if st["paused"] else "running"
    rows = [
        f"<span style='display:inline-block;width:14px;height:14px;border-radius:7px;"
        f"background:{colour};vertical-align:middle;margin-right:6px'></span>"
        f"<b style='color:{colour}'>{LIGHT_WORDS[light['state']]}</b> &nbsp; {contact}, {state}",
        f"<span id='hule-light' style='color:{colour}'>{html.escape(light['text'])}</span>",
        f"<span id='hule-light-energy'>the light judges {ENERGY_NAMES[light['energy']]}</span>",
        f"sim time <b>{st['t']:7.3f} s</b> of {st['t_end']:.1f} s &nbsp; "
        f"real-time factor <b>{st['realtime_factor']:.2f}</b>",
        f"tick lateness median <b>{st['lateness_median_ms']:.2f} ms</b>, "
        f"p99 <b>{st['lateness_p99_ms']:.2f} ms</b> &nbsp; step {st['step_ms']:.2f} ms",
        f"f_c <b>{st['f_c']:6.2f} N</b>",
        _energy_row(st),
    ]
    body = "<br>".join(rows)
    if light["state"] == "diverged":
        body += (
            "<div style='margin-top:6px;padding:6px;border-radius:4px;background:#fdecea;"
            f"color:#b71c1c'><b>Simulation diverged:</b> {html.escape(str(st['reason']))}<br>"
            "Press <b>Reset</b> to recover.</div>"
        )
    elif light["state"] == "cut":
        body += (
            "<div style='margin-top:6px;padding:6px;border-radius:4px;background:#fff3e0;"
            "color:#e65100'><b>The safety layer cut the drives:</b> the torques are off and "
            "the arm rests in the cuffs; the session runs on.<br>"
            "Press <b>Reset</b> to re-arm.</div>"
        )
    return f"<div id='hule-status' style='font-size:13px;line-height:1.55'>{body}</div>"
