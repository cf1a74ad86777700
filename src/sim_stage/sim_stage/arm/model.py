"""The simulated arm's MuJoCo model: the URDF, its servos, the spring-mounted plate and the flange sensor (pure).

:func:`build` loads the arm's URDF into MuJoCo (``mujoco.MjSpec``) and adds what a URDF cannot say:

* the joint servos of a ros2_control position-controlled arm: per joint a position actuator
  (gain k_p) and a velocity actuator (gain k_v), so the torque is
  ``k_p (q_ref - q) + k_v (qd_ff - qd)`` - a position loop with velocity feed-forward - with
  the arm's own weight compensated (every body's ``gravcomp``: the joints carry it, as the
  arm's controller does, so the flange still feels the tool's weight). The gains give each
  joint the bandwidth ``servo_bandwidth_hz`` at ``servo_damping_ratio`` on the joint-space
  inertia of the home pose: k_p = M_ii w^2, k_v = 2 zeta M_ii w.
* the environment: MuJoCo's contact stiffness is not a stiffness in N/m, so the tool presses
  on a plate mounted on a slide joint of known stiffness and damping along its normal, its
  weight compensated so that the spring is at rest until touched, damped at
  ``plate_damping_ratio`` of critical (a fixture's elastomer mount). The tool's ball and the
  plate touch through a stiff, damped contact (``contact_time_constant_s``, much faster than
  the spring), with friction ``friction``. The plate's pose is a parameter: a table or a wall.
  Its surface is flat (a 400 x 400 mm box) or, with ``plate_shape`` 'cylinder', the top of a
  cylinder of ``cylinder_radius_m`` whose axis (``cylinder_axis``, in the base frame, in the
  surface's plane) runs through the point below ``plate_position_m`` (a capsule 400 mm long:
  MuJoCo collides a ball with it in closed form); either rides the same spring along the
  normal at that point.
* the contact for sliding: one explicit pair (the tool's ball and the plate; nothing else
  collides), MuJoCo's elliptic friction cone at a raised ``impratio``, condim 4 (the ball's
  spin has torsional friction) and a friction reference of its own
  (``friction_time_constant_s``, MuJoCo's ``solreffriction``). MuJoCo solves a sliding
  contact's normal and friction forces together: on the cone's edge the friction's reference
  deceleration, ``b v`` for a sliding speed v, adds ``mu b v`` to the normal's, pushing the
  surfaces apart by about ``mu v b / k`` (k and b the reference's stiffness and damping). With
  the normal's own reference (4 ms: b = 526 1/s, k = 6.9e4 1/s^2) that is 46 um at 20 mm/s,
  against a pressed contact's 22 um: the contact opened every 5 ms and the force chattered
  between 0 and 12 N. A friction reference of 0.1 s (b = 21 1/s) makes it 9 um at 100 mm/s
  (measured: 10 um less than the pressed contact's 22 um), and the raised impratio keeps the
  friction at the cone (Coulomb's mu f_n) down to 0.3 mm/s; below that it creeps (doc/design.md
  has the measurements, bench/sliding_contact.py makes them).
* the flange sensor: a site at ``tool0`` with MuJoCo force and torque sensors, which give the
  force and torque the flange exerts on the tool (the body the site is on), in the site's
  frame - at rest, the tool's weight held up (test_arm_model pins the sign and the frame).

Units SI; angles rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from force_control.core.jit import kernel
from sim_stage.arm.description import FLANGE, TOOL_TIP
from sim_stage.errors import StageError

FloatArray = npt.NDArray[np.float64]

PLATE = 'plate'
PLATE_JOINT = 'plate_spring'
PLATE_GEOM = 'plate_surface'
SENSOR_SITE = 'ft_site'
FORCE_SENSOR = 'ft_force'
TORQUE_SENSOR = 'ft_torque'
PLATE_HALF_SIZE_M = (0.2, 0.2, 0.01)
# UR's tool-down pose: the tool along -z of the base, above the base's front.
HOME_RAD = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)


@dataclass(frozen=True)
class ArmModelParams:
    """The physics of the simulated arm and its plate (SI units).

    No defaults and no checks here: the sim_arm table (sim_stage.arm.params) holds each one's
    default, bounds and unit, and the reasons for the defaults."""

    timestep_s: float
    servo_bandwidth_hz: float
    servo_damping_ratio: float
    plate_stiffness_n_per_m: float
    plate_damping_ratio: float
    plate_mass_kg: float
    # The plate's surface: a point on it (the centre) and its outward normal (unit), in the base frame.
    plate_position_m: tuple[float, float, float]
    plate_normal: tuple[float, float, float]
    plate_shape: str
    cylinder_radius_m: float
    cylinder_axis: tuple[float, float, float]
    friction: float
    contact_time_constant_s: float
    friction_time_constant_s: float
    impratio: float
    home_rad: tuple[float, ...]


def _quat_z_to(normal: FloatArray) -> FloatArray:
    """The quaternion (w, x, y, z) turning +z onto the unit ``normal``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, normal)
    sine, cosine = float(np.linalg.norm(axis)), float(np.dot(z, normal))
    if sine < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if cosine > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    angle = math.atan2(sine, cosine)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis / sine)])


def build(urdf_text: str, params: ArmModelParams) -> mujoco.MjModel:
    """The arm's MuJoCo model (see the module docstring)."""
    try:
        spec = mujoco.MjSpec.from_string(urdf_text)
    except ValueError as exc:
        msg = f"the arm's URDF (robot_description_file) does not load in MuJoCo: {str(exc).strip()}"
        raise StageError(msg) from None
    if spec.body(FLANGE) is None:
        raise StageError(_no_body(FLANGE))
    spec.option.timestep = params.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = params.impratio
    joints = [joint.name for joint in spec.joints]
    for body in spec.bodies:
        body.gravcomp = 1.0
    tool = list(spec.geoms)  # the tool's ball is the URDF's only collision geometry
    for index, geom in enumerate(tool):
        geom.name = geom.name or f'tool_geom_{index}'
        geom.contype, geom.conaffinity = 0, 0  # the pair below is the only contact
    spec.body(FLANGE).add_site(name=SENSOR_SITE)
    spec.add_sensor(
        name=FORCE_SENSOR, type=mujoco.mjtSensor.mjSENS_FORCE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=SENSOR_SITE
    )
    spec.add_sensor(
        name=TORQUE_SENSOR, type=mujoco.mjtSensor.mjSENS_TORQUE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=SENSOR_SITE
    )
    normal = np.array(params.plate_normal, dtype=float)
    normal /= np.linalg.norm(normal)
    # The body's origin is on the surface; the box lies behind it along -normal.
    plate = spec.worldbody.add_body(name=PLATE, pos=list(params.plate_position_m), quat=list(_quat_z_to(normal)))
    plate.gravcomp = 1.0
    plate.add_joint(
        name=PLATE_JOINT,
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[0.0, 0.0, 1.0],
        stiffness=params.plate_stiffness_n_per_m,
        damping=2.0 * params.plate_damping_ratio * math.sqrt(params.plate_stiffness_n_per_m * params.plate_mass_kg),
    )
    box = plate.add_geom(name=PLATE_GEOM, mass=params.plate_mass_kg, **_surface(params, normal))
    box.contype, box.conaffinity = 0, 0
    for geom in tool:
        spec.add_pair(
            geomname1=geom.name,
            geomname2=PLATE_GEOM,
            condim=4,
            friction=[params.friction, params.friction, 0.005, 0.0001, 0.0001],
            solref=[params.contact_time_constant_s, 1.0],
            solreffriction=[params.friction_time_constant_s, 1.0],
        )
    for name in joints:
        spec.add_actuator(name=f'{name}_position', target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        spec.add_actuator(name=f'{name}_velocity', target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    model = spec.compile()
    for name in (FLANGE, TOOL_TIP):  # a fixed link MuJoCo fused into its parent is gone
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) < 0:
            raise StageError(_no_body(name))
    _tune_servos(model, joints, params)
    return model


PLATE_SHAPES = ('flat', 'cylinder')


def _surface(params: ArmModelParams, normal: FloatArray) -> dict[str, object]:
    """The plate's geom in its body's frame (origin on the surface, +z its normal): a box, or a
    capsule along the cylinder's axis whose top is the origin."""
    half = PLATE_HALF_SIZE_M
    if params.plate_shape == 'flat':
        return {'type': mujoco.mjtGeom.mjGEOM_BOX, 'size': list(half), 'pos': [0.0, 0.0, -half[2]]}
    if params.plate_shape != 'cylinder':
        msg = f'plate.shape {params.plate_shape!r}: accepted: one of {", ".join(PLATE_SHAPES)}'
        raise StageError(msg)
    axis = np.array(params.cylinder_axis, dtype=float)
    axis /= np.linalg.norm(axis)
    if abs(float(axis @ normal)) > 1e-6:
        msg = (
            f"plate.cylinder_axis {list(params.cylinder_axis)} is not in the surface's plane: it must be "
            f'perpendicular to plate.normal {list(params.plate_normal)}'
        )
        raise StageError(msg)
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, _quat_z_to(normal))
    local = rotation.reshape(3, 3).T @ axis  # the axis in the plate's frame
    radius = params.cylinder_radius_m
    return {
        'type': mujoco.mjtGeom.mjGEOM_CAPSULE,
        'size': [radius, half[0], 0.0],
        'pos': [0.0, 0.0, -radius],
        'quat': list(_quat_z_to(local)),
    }


def _no_body(name: str) -> str:
    return (
        f"the arm's URDF (robot_description_file) gives MuJoCo no body {name!r}: it needs links "
        f'{FLANGE!r} and {TOOL_TIP!r}, kept as bodies by <mujoco><compiler fusestatic="false"/></mujoco>'
    )


def _tune_servos(model: mujoco.MjModel, joints: list[str], params: ArmModelParams) -> None:
    """Set each joint's k_p and k_v from its joint-space inertia at home (see the module docstring)."""
    data = mujoco.MjData(model)
    data.qpos[: len(joints)] = params.home_rad
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    w = 2.0 * math.pi * params.servo_bandwidth_hz
    for name in joints:
        dof = model.joint(name).dofadr[0]
        k_p = inertia[dof, dof] * w * w
        k_v = 2.0 * params.servo_damping_ratio * inertia[dof, dof] * w
        position, velocity = model.actuator(f'{name}_position').id, model.actuator(f'{name}_velocity').id
        model.actuator_gainprm[position, 0], model.actuator_biasprm[position, :3] = k_p, (0.0, -k_p, 0.0)
        model.actuator_gainprm[velocity, 0], model.actuator_biasprm[velocity, :3] = k_v, (0.0, 0.0, -k_v)
        model.actuator_biastype[position] = model.actuator_biastype[velocity] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_gaintype[position] = model.actuator_gaintype[velocity] = mujoco.mjtGain.mjGAIN_FIXED


@dataclass(frozen=True)
class Indices:
    """Where the arm's pieces are in a built model: the joints' qpos/qvel slots, the actuators,
    the plate's slide, the sensors' data and the bodies."""

    joints: tuple[str, ...]
    qpos: npt.NDArray[np.int64]
    qvel: npt.NDArray[np.int64]
    position_actuators: npt.NDArray[np.int64]
    velocity_actuators: npt.NDArray[np.int64]
    plate_qpos: int
    plate_joint: int
    force: slice
    torque: slice
    flange: int
    tip: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> Indices:
        joints = tuple(
            model.joint(i).name for i in range(model.njnt) if model.joint(i).type[0] == mujoco.mjtJoint.mjJNT_HINGE
        )

        def adr(name: str) -> slice:
            sensor = model.sensor(name)
            return slice(int(sensor.adr[0]), int(sensor.adr[0]) + int(sensor.dim[0]))

        return cls(
            joints=joints,
            qpos=np.array([model.joint(j).qposadr[0] for j in joints]),
            qvel=np.array([model.joint(j).dofadr[0] for j in joints]),
            position_actuators=np.array([model.actuator(f'{j}_position').id for j in joints]),
            velocity_actuators=np.array([model.actuator(f'{j}_velocity').id for j in joints]),
            plate_qpos=int(model.joint(PLATE_JOINT).qposadr[0]),
            plate_joint=int(model.joint(PLATE_JOINT).id),
            force=adr(FORCE_SENSOR),
            torque=adr(TORQUE_SENSOR),
            flange=int(model.body(FLANGE).id),
            tip=int(model.body(TOOL_TIP).id),
        )


def flange_reading(data: mujoco.MjData, at: Indices) -> tuple[FloatArray, FloatArray]:
    """The flange sensor's raw force (N) and torque (N m) in tool0: what the flange exerts on the
    tool (its weight, inertia and the contact), before the tare and the sign of a published wrench."""
    return data.sensordata[at.force].copy(), data.sensordata[at.torque].copy()


def spring_force_n(model: mujoco.MjModel, data: mujoco.MjData, at: Indices) -> float:
    """The plate spring's force along the plate's normal (N, positive when pushed in)."""
    return -float(model.jnt_stiffness[at.plate_joint]) * float(data.qpos[at.plate_qpos])


# What surface_contact returns without a contact: no normal or point, no force.
NO_CONTACT = np.array([np.nan] * 3 + [0.0] * 4 + [np.nan] * 3)


def surface_contact(model: mujoco.MjModel, data: mujoco.MjData) -> FloatArray:
    """The tool's contact with the plate now, in the base frame: the surface's outward normal
    (unit, 3), the normal force on the tool (N, 1), the friction force on the tool (N, 3, in the
    surface's plane) and the contact's point on the surface (m, 3); :data:`NO_CONTACT` when the
    tool does not touch. The pair's first geom is the tool's, so MuJoCo's contact normal (its
    frame's first row) points from the tool into the plate."""
    if data.ncon == 0:
        return NO_CONTACT.copy()
    contacts = data.contact
    force = np.zeros(6)
    mujoco.mj_contactForce(model, data, 0, force)
    out = np.empty(10)
    contact_truth(contacts.frame[0], contacts.pos[0], float(contacts.dist[0]), force, out)
    return out


@kernel
def contact_truth(frame: FloatArray, position: FloatArray, dist: float, force: FloatArray, out: FloatArray) -> None:
    """:func:`surface_contact`'s numbers from MuJoCo's contact (its frame, rows the normal then
    the tangents; its position, the overlap's midpoint; its distance, negative in overlap) and
    mj_contactForce's answer (in the contact's frame, on the second geom), into ``out``."""
    for k in range(3):
        # On the tool: minus the force on the plate, from the contact frame to the base.
        on_tool = -(force[0] * frame[k] + force[1] * frame[3 + k] + force[2] * frame[6 + k])
        out[4 + k] = on_tool
        out[k] = -frame[k]  # the surface's outward normal: from the plate toward the tool
    along = out[4] * out[0] + out[5] * out[1] + out[6] * out[2]
    out[3] = along
    for k in range(3):
        out[4 + k] -= along * out[k]
        out[7 + k] = position[k] - out[k] * (dist / 2.0)  # the midpoint less half the overlap: the surface
