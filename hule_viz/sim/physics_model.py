"""The physics model: a compiled plant model without its geoms and lights, same trajectory.

Contacts are off in these models (the virtual wall is computed by the controller software, not
by MuJoCo contacts), so geoms only serve drawing; yet ``mj_step`` computes every geom's pose
(and every light's) at each physics step. :func:`split_models` compiles a spec twice: once as it
is (the *visual* model, for drawing), and once with every body's inertial set explicitly to the
compiled one (mass [kg], ipos [m], iquat, principal inertia [kg m^2]) and every geom and light
deleted (the *physics* model). Deleting geoms changes no body, joint, dof, actuator, tendon or
site, nor any of their ids; the inertia the compiler derived from geoms (``inertiafromgeom``)
is kept because it is now given explicitly. So the physics model's numbers, derived constants
(``dof_invweight0``, ``body_invweight0``, ``stat.meaninertia``, ...) included, equal the visual
model's, and its trajectory is the same to the last bit, at less cost per step
(`python benchmarks/step.py --flaws` prints one `mj_step` of both).

Two derived quantities are computed from geom sizes and are copied over from the visual model
so that the two models agree in every number but the geoms', lights' and names': the per-dof
length scale ``dof_length`` [m] (read by MuJoCo's sleep detection only, off in these models) and
the statistics ``stat.extent``, ``stat.center`` [m], ``stat.meansize`` [m] (visual scales).
Both compiles are checked: a model whose geoms do more than draw (contacts, fluid forces) is
refused, and the constants MuJoCo derives from the mass distribution must agree to the bit.

The physics model's arena (MuJoCo's constraint data and stack in each ``MjData``) is
:data:`PHYSICS_ARENA` unless the spec sets its own ``memory``: the compiler's default for these
models is 14 MiB, of which a period uses a few KiB (``MjData.maxuse_arena``; a joint limit's
rows when a joint reaches its range), and every copy of a session (a Z-width trial's branch) copied
all of it. The size changes no number of the simulation.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["PHYSICS_ARENA", "split_models"]

PHYSICS_ARENA = 1 << 20
"""Arena and stack of the physics model's ``MjData`` [bytes]: 1 MiB, about a hundred times what
a period of either plant uses (the dry friction used 9.2 KiB of constraint rows on the able
plant when it was a MuJoCo constraint), room for every joint limit row besides."""


def split_models(spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """(physics, visual) models of ``spec``: the physics one without geoms and lights.

    ``visual`` is ``spec`` compiled as it is; ``physics`` has the same bodies (same ids, same
    inertials), joints, dofs, actuators, tendons and sites, and no geom or light. ``spec`` is
    left edited (its geoms and lights deleted): make it for this call only.

    Raises:
        ValueError: the geoms do more than draw in this model (contacts, fluid forces), or
            the two compiled models disagree in their bodies or derived constants (a bug).
    """
    visual = spec.compile()
    _check_geoms_only_draw(visual)
    for body in spec.bodies:
        bid = int(body.id)  # the compiled id, valid after compile()
        if bid <= 0:  # the world body carries no inertia
            continue
        body.explicitinertial = True
        body.mass = float(visual.body_mass[bid])
        body.ipos = np.array(visual.body_ipos[bid], dtype=float)
        body.iquat = np.array(visual.body_iquat[bid], dtype=float)
        body.inertia = np.array(visual.body_inertia[bid], dtype=float)
        body.fullinertia = np.full(6, np.nan)  # NaN: the diagonal ``inertia`` applies
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    for geom in list(spec.geoms):
        spec.delete(geom)
    for light in list(spec.lights):
        spec.delete(light)
    if spec.memory < 0:  # the compiler's default: megabytes no step uses, copied with the data
        spec.memory = PHYSICS_ARENA
    physics = spec.compile()
    physics.dof_length[:] = visual.dof_length
    physics.stat.extent = visual.stat.extent
    physics.stat.center = visual.stat.center
    physics.stat.meansize = visual.stat.meansize
    _check_same_physics(physics, visual)
    return physics, visual


def _check_geoms_only_draw(m: mujoco.MjModel) -> None:
    """Raise ValueError if deleting ``m``'s geoms could change its physics: contacts enabled
    with a geom that can collide or an explicit pair, or a medium (fluid forces act on geoms)."""
    contact_off = bool(m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT) or (
        m.npair == 0 and not (np.any(m.geom_contype) and np.any(m.geom_conaffinity))
    )
    if not contact_off:
        raise ValueError("the model has contacts: its geoms are physics, not only drawing")
    if m.opt.density > 0.0 or m.opt.viscosity > 0.0:
        raise ValueError("the model has a medium (fluid forces act on geoms)")


_SAME = (
    "body_parentid", "body_mass", "body_inertia", "body_ipos", "body_iquat", "dof_bodyid",
    "dof_invweight0", "body_invweight0", "tendon_invweight0", "dof_M0", "actuator_acc0",
    "body_subtreemass", "tendon_length0", "actuator_length0",
)  # fmt: skip
"""The bodies, their inertials and the constants MuJoCo derives from the mass distribution at
compile time (the constraint solver's regularization reads some of them): they must not
depend on the geoms."""


def _check_same_physics(physics: mujoco.MjModel, visual: mujoco.MjModel) -> None:
    """Raise ValueError unless the fields of :data:`_SAME` and ``stat.meaninertia`` are equal
    to the bit in both models."""
    bad = [k for k in _SAME if not np.array_equal(getattr(physics, k), getattr(visual, k))]
    if physics.stat.meaninertia != visual.stat.meaninertia:
        bad.append("stat.meaninertia")
    if bad:
        raise ValueError(f"the model without geoms differs from the full one in {bad}")
