"""Cost of one 1 kHz control step, headless: plant alone, + impedance, + VDC (kernels / numpy),
on the ideal plant and on the ``able`` plant profile (docs/device.md) in the same run.

    python benchmarks/step.py                  # 3000 timed steps per configuration
    python benchmarks/step.py --steps 10000 --json
    python benchmarks/step.py --profile        # + cProfile of the VDC session step
    python benchmarks/step.py --flaws          # + one mj_step of able with each flaw off

Each configuration runs the square-path scenario (Fig. 5-7: regulation, then the path into
the wall) with the default plant: T = 1 ms, 10 MuJoCo substeps per control period. After a
warm-up (which also loads or compiles the numba kernels) every step is timed on its own with
``time.perf_counter_ns``; printed are the median, p90 and mean [us] and the real-time factor
T / step time, from the median (the machine's typical step) and from the mean (what a
headless run of that many steps achieves, scheduling hiccups included). "plant alone" is
``Plant.sample`` + ``Plant.advance`` holding the TRUE gravity torques of the start pose (the
arm stays put; nothing else is computed).

The machine may be shared, so the same run also times a fixed reference workload, 1000 bare
``mj_step`` calls on the same model (best of 5, before and after). ``ref`` in the table is a
step's median divided by the cost of 10 bare ``mj_step`` calls (the physics of one control
period): "plant alone" should then read a little above 1.0 on any machine, and ratios from two
machines compare where raw microseconds do not.

Targets (issue 3): VDC >= 5x real time (median <= 200 us), aim 20x (<= 50 us);
plant + impedance >= 10x (<= 100 us). The able plant (extra rotor, cuff and current-loop states,
LuGre friction applied before each physics step): at most 1.5x the ideal plant's step (2x
where the friction's supported mechanism costs more), printed as "able / ideal".
The configurations are timed interleaved, in rounds, so that a load change on a shared machine
hits all of them alike; the 1-minute load average is printed before and after (at 1 or more on
this 2-core machine another process competes and the ratios are not reliable).

A second interleaved run splits the VDC session step of each profile into its physics (the
period's ``mj_step``, timed inside the step) and the rest, and prints the ratio the able step
would have if its rest cost what the ideal one's does: the floor that the able model's physics
alone sets for the 1.5x target.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hule_viz.config import SessionConfig  # noqa: E402
from hule_viz.model import load_model  # noqa: E402
from hule_viz.plant_config import make_plant_config  # noqa: E402
from hule_viz.presets import build_session  # noqa: E402
from hule_viz.session import Session  # noqa: E402
from hule_viz.sim.plant import Plant  # noqa: E402

T_CONTROL = 1e-3  # s


def reference_workload(repeats: int = 5, n: int = 1000) -> float:
    """Best-of-``repeats`` time [s] of ``n`` bare mj_step calls on the ideal plant's physics
    model (the hule7 model as the plant steps it: without the geoms and lights it draws)."""
    robot = load_model("hule7")
    m = Plant(robot, make_plant_config("ideal")).m
    m.opt.timestep = T_CONTROL / 10
    d = mujoco.MjData(m)
    best = float("inf")
    for _ in range(repeats):
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(m, d)
        best = min(best, time.perf_counter() - t0)
    return best


def _session(controller: str, use_kernels: bool = True, profile: str = "ideal") -> Session:
    cfg = SessionConfig(scenario="square", controller=controller, t_f=2.0)  # type: ignore[arg-type]
    cfg.plant = make_plant_config(profile)
    s = build_session(cfg)
    if controller == "vdc":
        s.controller.use_kernels = use_kernels  # type: ignore[attr-defined]
        s.reset()
    return s


def _plant_step(profile: str = "ideal") -> Callable[[], object]:
    robot = load_model("hule7")
    plant = Plant(robot, make_plant_config(profile))
    pm = robot.pin_model
    tau_g = pin.computeGeneralizedGravity(pm, pm.createData(), robot.q_start.copy())

    def step() -> None:
        plant.sample()
        plant.advance(tau_g)

    return step


def _session_step(
    controller: str, use_kernels: bool = True, profile: str = "ideal"
) -> Callable[[], object]:
    holder = {"s": _session(controller, use_kernels, profile)}

    def step() -> None:
        s = holder["s"]
        if s.plant.time >= s.t_end - 2e-3:  # the scenario is over: start it again
            s.reset()
        if not s.step():
            raise RuntimeError(f"{controller} diverged: {s.reason}")

    return step


CONFIGS: dict[str, Callable[[], Callable[[], object]]] = {
    "plant alone": _plant_step,
    "plant + impedance": lambda: _session_step("impedance"),
    "plant + VDC (kernels)": lambda: _session_step("vdc", True),
    "plant + VDC (numpy)": lambda: _session_step("vdc", False),
    "able plant alone": lambda: _plant_step("able"),
    "able plant + VDC (kernels)": lambda: _session_step("vdc", True, "able"),
}
ABLE_PAIRS = {
    "plant alone": "able plant alone",
    "plant + VDC (kernels)": "able plant + VDC (kernels)",
}
"""Ideal configuration -> its able counterpart (the ratio the device target is about)."""


def time_steps(step: Callable[[], object], steps: int, warmup: int) -> np.ndarray:
    for _ in range(warmup):
        step()
    out = np.empty(steps)
    clock = time.perf_counter_ns
    for k in range(steps):
        t0 = clock()
        step()
        out[k] = clock() - t0
    return out * 1e-3  # us


def profile_vdc(steps: int, top: int) -> str:
    step = _session_step("vdc", True)
    for _ in range(500):
        step()
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(steps):
        step()
    prof.disable()
    buf = io.StringIO()
    st = pstats.Stats(prof, stream=buf)
    st.sort_stats("tottime").print_stats(top)
    st.sort_stats("cumulative").print_stats(top)
    return buf.getvalue()


def time_interleaved(
    factories: dict[str, Callable[[], Callable[[], object]]], steps: int, warmup: int, rounds: int
) -> dict[str, np.ndarray]:
    """Per-step times [us] of every configuration, ``rounds`` interleaved rounds of
    ``steps / rounds`` steps each (a load change on the machine hits all alike)."""
    stepper = {name: f() for name, f in factories.items()}
    for step in stepper.values():
        for _ in range(warmup):
            step()
    per = max(1, steps // rounds)
    out: dict[str, list[np.ndarray]] = {name: [] for name in stepper}
    for _ in range(rounds):
        for name, step in stepper.items():
            out[name].append(time_steps(step, per, 0))
    return {name: np.concatenate(v) for name, v in out.items()}


class _TimedMujoco:
    """``mujoco`` as the plant module sees it, with ``mj_step`` timed (the physics of a period).

    Every other attribute is MuJoCo's own (looked up through ``__getattr__``: a fraction of a
    microsecond more per period, alike for both profiles, counted in the rest). ``shadow``: a
    (model, data) pair stepped ``nstep`` times right after each timed call; its time is kept
    apart in ``shadow_ns`` (another plant's physics in the same place of the step: what it
    leaves in the caches for the code that follows).
    """

    def __init__(self) -> None:
        self.last_ns = 0
        self.shadow_ns = 0
        self.shadow: tuple[mujoco.MjModel, mujoco.MjData] | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(mujoco, name)

    def mj_step(self, m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        t0 = time.perf_counter_ns()
        mujoco.mj_step(m, d, nstep=nstep)
        t1 = time.perf_counter_ns()
        self.last_ns = t1 - t0
        if self.shadow is not None:
            sm, sd = self.shadow
            mujoco.mj_step(sm, sd, nstep=nstep)
            if sd.time > 1.0:  # keep it near its start pose (nothing holds the arm up)
                mujoco.mj_resetData(sm, sd)
            self.shadow_ns = time.perf_counter_ns() - t1


class _TimedFriction:
    """``hule_viz.sim.friction`` as the plant module sees it, with ``steps`` (the able plant's
    physics of a period: the friction and MuJoCo's ten steps) timed into ``timed.last_ns``."""

    def __init__(self, timed: _TimedMujoco) -> None:
        from hule_viz.sim import friction

        self._friction, self._timed = friction, timed

    def __getattr__(self, name: str) -> Any:
        return getattr(self._friction, name)

    def steps(self, *args: Any) -> None:
        t0 = time.perf_counter_ns()
        self._friction.steps(*args)
        self._timed.last_ns = time.perf_counter_ns() - t0


def physics_split(steps: int, warmup: int, rounds: int) -> dict[str, Any]:
    """The VDC session step of each profile split into its physics (the period's ``mj_step``,
    timed inside the step) and the rest (sensors, kinematics, wall, controller, bookkeeping).

    ``ratio_at_ideal_rest`` is the able / ideal ratio the step would have if the able plant's
    rest cost what the ideal one's does: (rest_ideal + physics_able) / (rest_ideal +
    physics_ideal), the floor that the able model's physics alone sets.

    A third configuration, ``ideal + able physics``, is the ideal session with the physics of
    a separate able plant run right after its own ``mj_step`` (untimed: ``shadow``): its rest
    is the ideal step's own code run in the caches that the able physics leaves behind.
    ``ratio_at_shadowed_rest`` = (that rest + physics_able) / ideal step is then the floor
    with the able physics' effect on the code around it; the able rest above it is the able
    plant's own extra work (force sensor chain, accelerometer, larger kinematics).
    """
    import hule_viz.sim.plant as plant_mod

    timed = _TimedMujoco()
    saved, saved_friction = plant_mod.mujoco, plant_mod.friction
    plant_mod.mujoco = timed  # type: ignore[assignment]
    plant_mod.friction = _TimedFriction(timed)  # type: ignore[assignment]
    shadow_plant = Plant(load_model("hule7"), make_plant_config("able"))
    shadow = (shadow_plant.m, shadow_plant.d)
    names = ("ideal", "able", "ideal + able physics")
    try:
        stepper = {
            "ideal": _session_step("vdc", True, "ideal"),
            "able": _session_step("vdc", True, "able"),
        }
        stepper[names[2]] = _session_step("vdc", True, "ideal")
        for p, step in stepper.items():
            timed.shadow = shadow if p == names[2] else None
            for _ in range(warmup):
                step()
        tot: dict[str, list[float]] = {p: [] for p in stepper}
        phys: dict[str, list[float]] = {p: [] for p in stepper}
        clock = time.perf_counter_ns
        for _ in range(rounds):
            for p, step in stepper.items():
                timed.shadow = shadow if p == names[2] else None
                for _ in range(max(1, steps // rounds)):
                    timed.shadow_ns = 0
                    t0 = clock()
                    step()
                    tot[p].append((clock() - t0 - timed.shadow_ns) * 1e-3)
                    phys[p].append(timed.last_ns * 1e-3)
    finally:
        plant_mod.mujoco = saved  # type: ignore[assignment]
        plant_mod.friction = saved_friction  # type: ignore[assignment]
        timed.shadow = None
    out: dict[str, Any] = {}
    for p in stepper:
        total, ph = np.asarray(tot[p]), np.asarray(phys[p])
        out[p] = {
            "median_us": float(np.median(total)),
            "physics_median_us": float(np.median(ph)),
            "rest_median_us": float(np.median(total - ph)),
        }
    i, a, sh = out["ideal"], out["able"], out[names[2]]
    out["ratio"] = a["median_us"] / i["median_us"]
    out["ratio_at_ideal_rest"] = (i["rest_median_us"] + a["physics_median_us"]) / (
        i["rest_median_us"] + i["physics_median_us"]
    )
    out["ratio_at_shadowed_rest"] = (sh["rest_median_us"] + a["physics_median_us"]) / (
        i["rest_median_us"] + i["physics_median_us"]
    )
    return out


FLAWS: dict[str, dict[str, float]] = {
    "able without dry friction": {"f_coulomb": 0.0},
    "able with rigid drives": {"k_j": 0.0, "c_j": 0.0},
    "able without cuffs": {"k_cuff": 0.0, "c_cuff": 0.0},
    "able without current loop": {"tau_a": 0.0},
}
"""The able profile with one flaw's physics off (fields of ``PlantConfig``)."""


def flaw_costs(rounds: int = 15, n: int = 300, warmup: int = 800) -> dict[str, float]:
    """Bare ``mj_step`` cost [us] (best of ``rounds`` interleaved rounds of ``n`` steps) of the
    ideal and able plants' physics models, of their full models (with the geoms and lights
    they draw: what the plant stepped before), and of able with each flaw of :data:`FLAWS` off,
    each from the state of its own VDC square-path session after ``warmup`` periods. The
    LuGre friction is not part of a bare ``mj_step`` (the plant applies it before each physics
    step): its cost is in the able physics of :func:`physics_split`."""
    variants = {"ideal": ("ideal", {}), "able": ("able", {})}
    variants.update({k: ("able", v) for k, v in FLAWS.items()})
    states: dict[str, tuple[mujoco.MjModel, mujoco.MjData]] = {}
    for name, (profile, over) in variants.items():
        cfg = SessionConfig(scenario="square", controller="vdc", t_f=2.0)
        cfg.plant = make_plant_config(profile, over)
        s = build_session(cfg)
        for _ in range(warmup):
            s.step()
        states[name] = (s.plant.m, s.plant.d)
        if not over:  # the same state on the full model (geoms and lights) the plant draws
            states[f"{name}, full model"] = (s.plant.visual, _state_on(s.plant.visual, s.plant.d))
    best = {name: float("inf") for name in states}
    for _ in range(rounds):
        for name, (m, d) in states.items():
            d2 = mujoco.MjData(m)
            _copy_state(d2, d)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d2, nstep=n)
            best[name] = min(best[name], (time.perf_counter() - t0) / n * 1e6)
    return best


def _copy_state(dst: mujoco.MjData, src: mujoco.MjData) -> None:
    """The state of ``src`` (time, qpos, qvel, act, ctrl, warm start) into ``dst`` (its model
    may differ from ``src``'s in geoms and lights only)."""
    dst.time = src.time
    for field in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart"):
        getattr(dst, field)[:] = getattr(src, field)


def _state_on(m: mujoco.MjModel, src: mujoco.MjData) -> mujoco.MjData:
    d = mujoco.MjData(m)
    _copy_state(d, src)
    return d


def run(args: argparse.Namespace) -> dict[str, Any]:
    load_before = os.getloadavg()[0]
    ref_before = reference_workload()
    results: dict[str, dict[str, float]] = {}
    times = time_interleaved(CONFIGS, args.steps, args.warmup, args.rounds)
    for name, us in times.items():
        results[name] = {
            "median_us": float(np.median(us)),
            "p90_us": float(np.percentile(us, 90)),
            "mean_us": float(np.mean(us)),
            "realtime_factor_median": T_CONTROL / (float(np.median(us)) * 1e-6),
            "realtime_factor_mean": T_CONTROL / (float(np.mean(us)) * 1e-6),
        }
    split = physics_split(args.steps, args.warmup, args.rounds)
    flaws = flaw_costs() if args.flaws else None
    ref_after = reference_workload()
    ref = min(ref_before, ref_after)
    unit_us = ref / 1000 * 10 * 1e6  # 10 bare mj_step calls [us]
    for r in results.values():
        r["ref_ratio"] = r["median_us"] / unit_us
    vdc = results["plant + VDC (kernels)"]
    imp = results["plant + impedance"]
    able = {
        ideal: results[a]["median_us"] / results[ideal]["median_us"]
        for ideal, a in ABLE_PAIRS.items()
    }
    return {
        "steps": args.steps,
        "warmup": args.warmup,
        "substeps": SessionConfig().plant.substeps,
        "reference_1000_mj_step_ms": {"before": ref_before * 1e3, "after": ref_after * 1e3},
        "reference_unit_us": unit_us,
        "load_average_1min": {"before": load_before, "after": os.getloadavg()[0]},
        "results": results,
        "able_over_ideal": able,
        "physics_split": split,
        "mj_step_us": flaws,
        "targets_met": {
            "able VDC step <= 1.5 x ideal": able["plant + VDC (kernels)"] <= 1.5,
            "vdc_5x (median <= 200 us)": vdc["median_us"] <= 200.0,
            "vdc_20x (median <= 50 us)": vdc["median_us"] <= 50.0,
            "impedance_10x (median <= 100 us)": imp["median_us"] <= 100.0,
        },
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000, help="timed control steps per config")
    ap.add_argument("--warmup", type=int, default=500, help="untimed steps before timing")
    ap.add_argument("--rounds", type=int, default=10, help="interleaved timing rounds")
    ap.add_argument("--profile", action="store_true", help="cProfile the VDC session step")
    ap.add_argument("--top", type=int, default=18, help="profile entries to print")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument(
        "--flaws", action="store_true", help="+ one mj_step of able with each flaw off in turn"
    )
    args = ap.parse_args()
    res = run(args)
    if args.profile:
        res["profile"] = profile_vdc(args.steps, args.top)
    if args.json:
        print(json.dumps(res))
        return 0
    r = res["reference_1000_mj_step_ms"]
    print(
        f"reference: 1000 mj_step = {r['before']:.2f} ms before, {r['after']:.2f} ms after; "
        f"unit (10 mj_step) = {res['reference_unit_us']:.1f} us"
    )
    print(f"{res['steps']} steps after {res['warmup']} warm-up, {res['substeps']} substeps/step")
    load = res["load_average_1min"]
    busy = max(load.values()) >= 1.0
    print(
        f"load average (1 min) {load['before']:.2f} before, {load['after']:.2f} after"
        + ("  ** another process shares the cores: the ratios are not reliable **" if busy else "")
        + "\n"
    )
    print(
        f"{'configuration':<24}{'median us':>10}{'p90 us':>9}{'mean us':>9}"
        f"{'RTF median':>12}{'RTF mean':>10}{'ref':>7}"
    )
    for name, v in res["results"].items():
        print(
            f"{name:<24}{v['median_us']:>10.1f}{v['p90_us']:>9.1f}{v['mean_us']:>9.1f}"
            f"{v['realtime_factor_median']:>12.1f}{v['realtime_factor_mean']:>10.1f}"
            f"{v['ref_ratio']:>7.2f}"
        )
    print(
        "\nable / ideal (median):",
        json.dumps({k: round(v, 2) for k, v in res["able_over_ideal"].items()}),
    )
    sp = res["physics_split"]
    print("\nVDC session step split (a separate interleaved run, median us):")
    print(f"{'profile':<22}{'step':>8}{'physics':>9}{'rest':>8}")
    for p in ("ideal", "able", "ideal + able physics"):
        v = sp[p]
        print(
            f"{p:<22}{v['median_us']:>8.1f}{v['physics_median_us']:>9.1f}"
            f"{v['rest_median_us']:>8.1f}"
        )
    print(
        f"able / ideal {sp['ratio']:.2f}; with the ideal plant's rest: "
        f"{sp['ratio_at_ideal_rest']:.2f} (the floor set by the able model's physics)"
    )
    print(
        f"with the rest the ideal step has after an able mj_step: "
        f"{sp['ratio_at_shadowed_rest']:.2f} (the floor with the able physics' cache footprint;"
        f" 'ideal + able physics' steps a separate able plant after the ideal mj_step, untimed)"
    )
    if res["mj_step_us"] is not None:
        costs = res["mj_step_us"]
        print("\none mj_step (best of 15 interleaved rounds of 300), and what each flaw costs:")
        for name, us in costs.items():
            if name in ("ideal", "able"):
                extra = ""
            elif name.endswith("full model"):
                base = costs[name.split(",")[0]]
                extra = f"  (the geoms and lights: {us - base:+.2f}, {us / base - 1:+.0%})"
            else:
                extra = f"  (switching the flaw off alone saves {costs['able'] - us:.2f})"
            print(f"  {name:<28}{us:6.2f} us{extra}")
        print("  (the flaws' savings overlap: they add up to more than able - ideal)")
    print("targets met:", json.dumps(res["targets_met"]))
    if args.profile:
        print("\ncProfile, VDC session step (kernels):\n")
        print(res["profile"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
