"""The purely inertial axis 1/(J s^2) of Bruzzone & Bozzini, Section 2, in MuJoCo.

One hinge about z with inertia J (kg m^2), no gravity, no friction. ``InertialAxis`` wraps
the MuJoCo model with named accessors; the closed-form discrete loop that the tuning
uses is ``fo_envs.controllers.pdd.step_response``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

XML_PATH = Path(__file__).with_name("inertial_axis.xml")


class InertialAxis:
    """MuJoCo wrapper: ``angle()``, ``velocity()``, ``set_state``, ``set_inertia``."""

    def __init__(self, inertia: float = 1.0, xml_path: Path = XML_PATH):
        self.model = mujoco.MjModel.from_xml_path(str(xml_path))
        self.data = mujoco.MjData(self.model)
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "theta")
        self._qadr = int(self.model.jnt_qposadr[jid])
        self._vadr = int(self.model.jnt_dofadr[jid])
        self._body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "rotor")
        self.set_inertia(inertia)

    @property
    def inertia(self) -> float:
        """J (kg m^2): the rotor's moment of inertia about the hinge."""
        return float(self.model.body_inertia[self._body][2])

    def set_inertia(self, inertia: float) -> None:
        if not (np.isfinite(inertia) and inertia > 0):
            raise ValueError(f"inertia J must be finite and > 0 kg m^2, got {inertia!r}")
        self.model.body_inertia[self._body] = inertia  # the centre of mass is on the axis
        mujoco.mj_setConst(self.model, self.data)

    def angle(self) -> float:
        return float(self.data.qpos[self._qadr])

    def velocity(self) -> float:
        return float(self.data.qvel[self._vadr])

    def set_state(self, theta: float = 0.0, omega: float = 0.0) -> None:
        self.data.qpos[self._qadr] = theta
        self.data.qvel[self._vadr] = omega
        mujoco.mj_forward(self.model, self.data)

    def acceleration(self) -> float:
        """qacc after the last forward pass (rad/s^2); tau / J for this plant."""
        return float(self.data.qacc[self._vadr])


def replicated_model(single: mujoco.MjModel, n: int) -> mujoco.MjModel:
    """n rotors like ``single``'s (its inertia, time step and integrator; no visuals) in one model:
    the batched env's physics (``batched.InertialAxisBatch``). Each rotor is one hinge of its own
    tree, so one ``mj_step`` of the n gives each rotor exactly the single model's step, bit for bit
    (tests/envs/test_inertial_axis_batched.py), for about a fifth of n steps' cost (docs/benchmark.md,
    *Vector envs*): MuJoCo's cost per step is mostly fixed, not per degree of freedom."""
    body = mujoco.mj_name2id(single, mujoco.mjtObj.mjOBJ_BODY, "rotor")
    inertia = " ".join(repr(float(v)) for v in single.body_inertia[body])
    bodies = "".join(f'<body name="rotor{i}" pos="{i} 0 0"><joint name="theta{i}" type="hinge" axis="0 0 1"/>'
                     f'<inertial pos="0 0 0" mass="1" diaginertia="{inertia}"/></body>' for i in range(n))
    motors = "".join(f'<motor name="tau{i}" joint="theta{i}"/>' for i in range(n))
    integrator = mujoco.mjtIntegrator(single.opt.integrator).name.removeprefix("mjINT_")
    xml = (f'<mujoco><option gravity="0 0 0" integrator="{integrator}"/>'
           f"<worldbody>{bodies}</worldbody><actuator>{motors}</actuator></mujoco>")
    model = mujoco.MjModel.from_xml_string(xml)
    model.opt.timestep = single.opt.timestep
    return model
