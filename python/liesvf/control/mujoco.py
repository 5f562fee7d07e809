"""Physics in the loop: the C++ velocity controller driving an arm simulated by MuJoCo, gravity on.

The model is MuJoCo's own import of the URDF (``mujoco`` on PyPI reads URDF), made loadable offline by
:func:`mujoco_urdf`: mesh geometry (files that are often missing, e.g. ``package://`` paths) is replaced by simple
collision shapes, a cylinder of radius ``radius`` from each link's origin towards each child joint (shortened by
``radius`` at both ends so neighbours do not touch), and fixed links are kept as bodies so the tool frame exists.
Masses and inertias are the URDF's.

**The loop** (:func:`simulate_mujoco`), every control period ``1 / rate`` s:

1. the controller reads the measured joint positions ``q`` (MuJoCo's ``qpos``) and returns ``q_dot_cmd``
   (``VelocityController.update``: DLS + null space + limits, as on a real arm);
2. the joint reference integrates the command, ``q_ref += q_dot_cmd / rate``, kept inside the URDF's joint
   limits, and ``q_dot_ref`` is the velocity of that clipped reference (as the velocity interface of a robot
   driver does: it never commands past a limit, so neither the reference nor its velocity can push against one);
3. a computed-torque PD with MuJoCo's own model tracks it,
   ``tau = M(q) (w^2 (q_ref - q) + 2 zeta w (q_dot_ref - q_dot)) + qfrc_bias`` (``qfrc_bias``: gravity and
   Coriolis), clipped to the URDF's effort limits; ``w = 2 pi bandwidth``, ``zeta = 1``: every joint a critically
   damped second-order system of that bandwidth, as a well-tuned joint driver. Joints outside the controlled chain
   (e.g. gripper fingers) are held where they start by the same law. MuJoCo integrates steps of at most
   ``max_timestep`` (an integer number per control period, ``implicitfast``); a simulation MuJoCo flags as unstable
   raises FloatingPointError.

Poses are in the chain's base frame (``liesvf.Robot``'s convention); MuJoCo's world is the URDF's root link.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np


def _require():
    from ..extras import require

    require("sim", "physics simulation (--sim mujoco)")
    import mujoco

    return mujoco


def _origin(el) -> Tuple[np.ndarray, np.ndarray]:
    o = el.find("origin")
    xyz = np.array([float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()])
    rpy = np.array([float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()])
    return xyz, rpy


def _rpy_aligning_z(d: np.ndarray) -> str:
    """URDF rpy (R = Rz(y) Ry(p) Rx(r)) of a frame whose z axis is along ``d``."""
    d = d / np.linalg.norm(d)
    pitch = math.atan2(math.hypot(d[0], d[1]), d[2])
    yaw = math.atan2(d[1], d[0])
    return f"0 {pitch:.12g} {yaw:.12g}"


def mujoco_urdf(urdf_path: str, radius: float = 0.04) -> str:
    """The URDF at ``urdf_path`` as text MuJoCo compiles offline (module docstring). Raises ValueError on a file
    that is not URDF."""
    try:
        root = ET.parse(urdf_path).getroot()
    except ET.ParseError as e:
        raise ValueError(f"{urdf_path}: not an XML file ({e})") from None
    except OSError as e:
        raise FileNotFoundError(f"{urdf_path}: {e}") from None
    if root.tag != "robot":
        raise ValueError(f"{urdf_path}: not a URDF (root element <{root.tag}>)")
    for old in root.findall("mujoco"):
        root.remove(old)
    links = {link.get("name"): link for link in root.findall("link")}
    for link in links.values():
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                if el.find("geometry/mesh") is not None:
                    link.remove(el)
    for joint in root.findall("joint"):
        parent = links.get(joint.find("parent").get("link"))
        xyz, _ = _origin(joint)
        length = float(np.linalg.norm(xyz)) - 2 * radius
        if parent is None or length <= 1e-3:
            continue
        col = ET.SubElement(parent, "collision")
        ET.SubElement(col, "origin", xyz=" ".join(f"{v:.12g}" for v in xyz / 2), rpy=_rpy_aligning_z(xyz))
        geometry = ET.SubElement(col, "geometry")
        ET.SubElement(geometry, "cylinder", radius=f"{radius:g}", length=f"{length:.12g}")
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="true", balanceinertia="true")
    return ET.tostring(root, encoding="unicode")


class MujocoArm:
    """A URDF arm in MuJoCo, indexed like the chain of ``liesvf.Robot(urdf, base, tip)``.

    ``fk(q)`` / ``jacobian(q)``: MuJoCo's forward kinematics of the tip in the base frame (4x4) and its geometric
    Jacobian ``[v; omega]`` (6 x dof) in the base frame at the tip origin: the conventions of ``liesvf.Robot``,
    computed independently (used by the cross-check test).
    """

    def __init__(self, urdf_path: str, base: str, tip: str, joint_names: Sequence[str], *, radius: float = 0.04,
                 timestep: float = 1e-3):
        mujoco = _require()
        self.mujoco = mujoco
        try:
            self.model = mujoco.MjModel.from_xml_string(mujoco_urdf(urdf_path, radius))
        except ValueError as e:
            raise ValueError(f"{urdf_path}: MuJoCo cannot load it ({e})") from None
        self.model.opt.timestep = timestep
        self.model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        self.data = mujoco.MjData(self.model)
        names = [self.model.body(i).name for i in range(self.model.nbody)]
        for link in (base, tip):
            if link not in names:
                raise ValueError(f"{urdf_path}: MuJoCo's model has no body {link!r}")
        self.base_body, self.tip_body = names.index(base), names.index(tip)
        jnames = [self.model.joint(i).name for i in range(self.model.njnt)]
        missing = [j for j in joint_names if j not in jnames]
        if missing:
            raise ValueError(f"{urdf_path}: MuJoCo's model lacks the joint(s) {', '.join(missing)}")
        self.qpos_index = np.array([self.model.joint(j).qposadr[0] for j in joint_names])
        self.dof_index = np.array([self.model.joint(j).dofadr[0] for j in joint_names])
        hinge_slide = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        others = [i for i in range(self.model.njnt)
                  if int(self.model.jnt_type[i]) in hinge_slide and jnames[i] not in joint_names]
        self.other_dofs = np.array([self.model.jnt_dofadr[i] for i in others], int)
        self.other_qpos = np.array([self.model.jnt_qposadr[i] for i in others], int)

    def set_q(self, q: np.ndarray, qdot: Optional[np.ndarray] = None) -> None:
        self.data.qpos[self.qpos_index] = q
        self.data.qvel[:] = 0.0
        if qdot is not None:
            self.data.qvel[self.dof_index] = qdot
        self.mujoco.mj_forward(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.qpos_index].copy()

    @property
    def qdot(self) -> np.ndarray:
        return self.data.qvel[self.dof_index].copy()

    def _frame(self, body: int) -> np.ndarray:
        t = np.eye(4)
        t[:3, :3] = self.data.xmat[body].reshape(3, 3)
        t[:3, 3] = self.data.xpos[body]
        return t

    def tip_pose(self) -> np.ndarray:
        """The tip in the base frame at the current state (after a step or :meth:`set_q`)."""
        return np.linalg.solve(self._frame(self.base_body), self._frame(self.tip_body))

    def fk(self, q: np.ndarray) -> np.ndarray:
        self.set_q(q)
        return self.tip_pose()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        self.set_q(q)
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv))
        self.mujoco.mj_jacBody(self.model, self.data, jacp, jacr, self.tip_body)
        r_base = self.data.xmat[self.base_body].reshape(3, 3)
        return np.vstack([r_base.T @ jacp[:, self.dof_index], r_base.T @ jacr[:, self.dof_index]])


@dataclass
class PhysicsParams:
    """The joint-space tracking loop of :func:`simulate_mujoco` (module docstring)."""

    bandwidth: float = 20.0     # Hz, PD bandwidth of every joint
    max_timestep: float = 1e-3  # s, MuJoCo's step (the control period split into equal steps no longer)
    radius: float = 0.04        # m, collision cylinders replacing meshes


def simulate_mujoco(robot, field, q0, *, urdf: str, rate: float = 1000.0, seconds: float = 10.0,
                    target_changes: Sequence[Tuple[float, np.ndarray]] = (), params: PhysicsParams = PhysicsParams(),
                    **controller_overrides) -> dict:
    """Run ``liesvf.VelocityController(robot, field)`` at ``rate`` against MuJoCo's dynamics of ``urdf`` (the
    same URDF as ``robot``) from rest at ``q0``. ``target_changes``: ``[(t, H)]`` ``set_target`` calls during the
    run. ``controller_overrides``: ControllerParams fields (``period`` defaults to ``1 / rate``).

    Returns the keys of :func:`liesvf.control.simulate` (one row per control period, measured before its
    command: ``t, q, pose`` (xyz + rotation vector), ``command, position_error, rotation_error, fault, target``)
    plus ``q_ref`` (the integrated command), ``tracking_error`` (``|q_ref - q|_inf``, rad), ``torque_saturated``
    (an effort limit clipped the PD torque), ``at_limit`` (a chain joint within 1e-3 rad of its URDF limit),
    ``contact`` (MuJoCo found a contact: the arm's collision shapes touch each other) and ``info`` (the physics
    settings)."""
    from .. import _core
    from .. import lie

    rate = float(rate)
    if not (math.isfinite(rate) and rate > 0) or not (math.isfinite(seconds) and seconds > 0):
        raise ValueError("simulate_mujoco: rate and seconds must be positive")
    q0 = np.asarray(q0, dtype=np.float64)
    if q0.shape != (robot.dof,):
        raise ValueError(f"simulate_mujoco: q0 needs {robot.dof} values, got {q0.size}")
    period = 1.0 / rate
    substeps = max(1, int(math.ceil(period / params.max_timestep - 1e-9)))
    arm = MujocoArm(urdf, robot.base_link, robot.tip_link, robot.joint_names, radius=params.radius,
                    timestep=period / substeps)
    controller_overrides.setdefault("period", period)
    ctrl = _core.VelocityController(robot, field, None, **controller_overrides)
    changes = sorted(((float(t), np.asarray(h, dtype=np.float64)) for t, h in target_changes), key=lambda c: c[0])

    m, d, mujoco = arm.model, arm.data, arm.mujoco
    arm.set_q(q0)
    held = d.qpos[arm.other_qpos].copy()
    w = 2 * math.pi * params.bandwidth
    kp, kd = w * w, 2 * w
    accel = np.zeros(m.nv)
    tau_pd = np.zeros(m.nv)
    effort = _efforts(urdf, [m.joint(j).name for j in range(m.njnt)], m.jnt_dofadr, m.nv)

    steps = int(round(seconds * rate)) + 1
    n = robot.dof
    out = {k: np.zeros((steps, n)) for k in ("q", "q_ref", "command")}
    pose = np.zeros((steps, 4, 4))
    targets = np.zeros((steps, 4, 4))
    pos_err, rot_err, track, sat, contact = (np.zeros(steps) for _ in range(5))
    faults = []
    q_ref = q0.copy()
    lim = robot.joint_limits
    k_change = 0
    for k in range(steps):
        t = k * period
        while k_change < len(changes) and changes[k_change][0] <= t + 1e-12:
            ctrl.set_target(changes[k_change][1], t)
            k_change += 1
        q = arm.q
        qdot_cmd = np.asarray(ctrl.update(q, t, t), dtype=np.float64)      # simulated time for the watchdogs
        target = targets[k] = ctrl.target
        faults.append(ctrl.fault.name)
        x = arm.tip_pose()
        out["q"][k], out["q_ref"][k], out["command"][k], pose[k] = q, q_ref, qdot_cmd, x
        pos_err[k] = np.linalg.norm(x[:3, 3] - target[:3, 3])
        rot_err[k] = np.linalg.norm(lie.SO3.log(target[:3, :3].T @ x[:3, :3]))
        track[k] = np.abs(q_ref - q).max()
        q_next = np.clip(q_ref + qdot_cmd * period, lim.lower, lim.upper)
        qdot_ref = (q_next - q_ref) / period            # the velocity the driver really commands (0 at a limit)
        q_ref = q_next
        for _ in range(substeps):
            accel[arm.dof_index] = kp * (q_ref - d.qpos[arm.qpos_index]) + kd * (qdot_ref - d.qvel[arm.dof_index])
            if len(arm.other_dofs):
                accel[arm.other_dofs] = kp * (held - d.qpos[arm.other_qpos]) - kd * d.qvel[arm.other_dofs]
            mujoco.mj_mulM(m, d, tau_pd, accel)
            tau = tau_pd + d.qfrc_bias
            clipped = np.clip(tau, -effort, effort)
            sat[k] = sat[k] or bool(np.any(clipped != tau))
            d.qfrc_applied[:] = clipped
            mujoco.mj_step(m, d)
            contact[k] = contact[k] or d.ncon > 0
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.all(np.isfinite(d.qpos)):
            raise FloatingPointError(f"MuJoCo's simulation became unstable at t = {t:.3f} s")
    at_limit = np.any((out["q"] <= lim.lower + 1e-3) | (out["q"] >= lim.upper - 1e-3), axis=1)
    rotvec = lie.SO3.log(pose[:, :3, :3])
    return dict(t=np.arange(steps) * period, q=out["q"], pose=np.concatenate([pose[:, :3, 3], rotvec], axis=1),
                command=out["command"], position_error=pos_err, rotation_error=rot_err,
                fault=np.asarray(faults, dtype=str), target=targets, q_ref=out["q_ref"], tracking_error=track,
                torque_saturated=sat.astype(bool), at_limit=at_limit, contact=contact.astype(bool),
                info=dict(bandwidth_hz=params.bandwidth, substeps=substeps, timestep=m.opt.timestep,
                          gravity=m.opt.gravity.tolist(), contacts_at_end=int(d.ncon)))


def _efforts(urdf: str, joints: Sequence[str], dofadr: np.ndarray, nv: int) -> np.ndarray:
    """Per MuJoCo dof, the URDF ``<limit effort>`` of its joint (inf where there is none)."""
    by_name = {j.get("name"): j for j in ET.parse(urdf).getroot().findall("joint")}
    out = np.full(nv, np.inf)
    for name, adr in zip(joints, dofadr):
        lim = by_name[name].find("limit") if name in by_name else None
        if lim is not None and float(lim.get("effort", "0")) > 0:
            out[adr] = float(lim.get("effort"))
    return out
