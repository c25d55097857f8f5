"""One episode's physical parameters on a compiled model: the passenger, friction, servos, belt speed.

The env compiles a model once per terrain and reuses it; an episode's domain-randomisation draw
(:class:`~flipper_rl.sim.randomization.Perturbation`) changes only numbers in that model, so every
reset first restores the nominal values kept here and then applies the new draw. Passenger mass and
centre of mass are the passenger body's inertial parameters; ``mj_setConst`` then recomputes what
depends on them (subtree masses).
"""

from __future__ import annotations

import mujoco
import numpy as np

from flipper_rl.sim.randomization import Perturbation
from flipper_rl.sim.robot import RobotHandles


class ModelParameters:
    """Nominal values of everything a perturbation changes, and the code that applies one.

    Args:
        model: The compiled scene (robot + terrain).
        robot: Handles into it.
    """

    def __init__(self, model: mujoco.MjModel, robot: RobotHandles):
        self.model = model
        pid = robot.passenger_id
        self.passenger_id = pid
        self.mass0 = float(model.body_mass[pid])
        self.inertia0 = model.body_inertia[pid].copy()
        self.ipos0 = model.body_ipos[pid].copy()
        robot_geoms = np.isin(model.geom_bodyid, _subtree(model, robot.chassis_id))
        self.terrain_geoms = np.flatnonzero(~robot_geoms)
        self.friction0 = model.geom_friction[self.terrain_geoms, 0].copy()
        self.actuators = robot.actuator_ids
        self.gain0 = model.actuator_gainprm[self.actuators, 0].copy()
        self.bias0 = model.actuator_biasprm[self.actuators, 1].copy()
        self.force0 = model.actuator_forcerange[self.actuators].copy()
        self.belt_nominal = robot.belt_nominal
        self.dofs = robot.flipper_qvel
        self.damping0 = model.dof_damping[self.dofs].copy()
        # a seat cushion (robot option): its spring and damper scale with the passenger's mass, so that
        # the seated body's resonance and damping ratio stay those of the description
        cushion = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "cushion")
        self.cushion = None if cushion < 0 else (cushion, int(model.jnt_dofadr[cushion]))
        if self.cushion is not None:
            self.cushion0 = (float(model.jnt_stiffness[cushion]), float(model.dof_damping[self.cushion[1]]))

    def apply(self, data: mujoco.MjData, p: Perturbation, passenger_kg: float | None,
              passenger_com_dz_m: float = 0.0) -> None:
        """Restore the nominal model, then apply ``p`` (``passenger_kg``: the env's own passenger, which
        wins over ``p``'s drawn mass: a matrix cell's passenger is that cell's; ``passenger_com_dz_m``
        adds to ``p``'s shift)."""
        m = self.model
        mass = passenger_kg if passenger_kg is not None else p.passenger_kg
        mass = self.mass0 if mass is None else float(mass)
        # A body's inertia scales with its mass at a fixed shape.
        m.body_mass[self.passenger_id] = mass
        m.body_inertia[self.passenger_id] = self.inertia0 * (mass / self.mass0)
        dz = p.passenger_com_dz_m + passenger_com_dz_m
        m.body_ipos[self.passenger_id] = self.ipos0 + (p.passenger_com_dx_m, 0.0, dz)
        m.geom_friction[self.terrain_geoms, 0] = self.friction0 * p.friction_scale
        strength = p.servo_strength_scale
        m.actuator_gainprm[self.actuators, 0] = self.gain0 * strength
        m.actuator_biasprm[self.actuators, 1] = self.bias0 * strength
        m.actuator_forcerange[self.actuators] = self.force0 * strength
        # No-load speed = torque limit / damping: scale the damping so that speed scales by servo_speed_scale.
        m.dof_damping[self.dofs] = self.damping0 * strength / p.servo_speed_scale
        if self.cushion is not None:
            joint, dof = self.cushion
            m.jnt_stiffness[joint] = self.cushion0[0] * mass / self.mass0
            m.dof_damping[dof] = self.cushion0[1] * mass / self.mass0
        mujoco.mj_setConst(m, data)


def _subtree(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Ids of ``root`` and every body below it."""
    ids = [root]
    for b in range(root + 1, model.nbody):
        if model.body_parentid[b] in ids:
            ids.append(b)
    return np.array(ids)


def delay_substeps(delay_s: float, physics_dt_s: float, n_substeps: int) -> int:
    """Physics steps an action waits before the servos see it (below one control step).

    Raises:
        ValueError: A delay of a whole control step or more.
    """
    steps = int(round(delay_s / physics_dt_s))
    if steps >= n_substeps:
        raise ValueError(f"action_delay_s={delay_s!r} is {steps} physics steps; allowed: below one control step "
                         f"({n_substeps} steps)")
    return steps


def split_chunks(chunks: list[int], delay: int) -> list[tuple[int, bool, bool]]:
    """The physics pieces of a step as (steps, apply the new action before them, sample the IMU after
    them): the action is applied ``delay`` physics steps into the step, the IMU samples at the ends of
    the step's ``chunks`` as without a delay."""
    out: list[tuple[int, bool, bool]] = []
    done, applied = 0, False
    for chunk in chunks:
        if not applied and done + chunk > delay:
            before = delay - done
            if before > 0:
                out.append((before, False, False))
            out.append((chunk - before, True, True))
            applied = True
        else:
            out.append((chunk, False, True))
        done += chunk
    return out
