"""What travels between the nodes: topic names, the command's sample echo, the state layout.

Topic names and types follow ros2_control, so the controller runs unchanged on an arm with
``force_torque_sensor_broadcaster``, ``joint_state_broadcaster`` and a
``JointGroupVelocityController``. Names are relative (remap them the usual ROS way).

The one addition to the standard messages: the controller echoes the stamp of the wrench
sample a velocity or position command answers in the command's ``layout.dim[0].label``
(``"sample_ns=<stamp>"``), and a twist carries it as its header stamp. ros2_control ignores the
layout (MoveIt Servo reads the stamp as the command's time, which the sample's is), and the
stage uses the echo to match command n to sample n exactly (lockstep) and to measure the
loop's latency (real time).

The controller's per-cycle state is a force_control_msgs/ControllerState (named,
unit-suffixed fields; the package is built into the venv by make). ``STATE_FIELDS`` names the
columns a state row has wherever one is handled as numbers: the controller core's rows, the
bag decoder's matrix, the analysis. Bags recorded before the message existed hold a
Float64MultiArray whose layout label lists ``LEGACY_STATE_FIELDS``, space-separated.
"""

from __future__ import annotations

WRENCH_TOPIC = 'force_torque_sensor_broadcaster/wrench'
JOINT_STATES_TOPIC = 'joint_states'
COMMAND_TOPIC = 'velocity_controller/commands'
POSITION_COMMAND_TOPIC = 'forward_position_controller/commands'  # ros2_control's forward position controller
TWIST_COMMAND_TOPIC = 'servo_node/delta_twist_cmds'  # MoveIt Servo's Cartesian twist input
# An N-joint ros2_control arm's forward command controllers (one value per joint, in the URDF's
# order), and MoveIt Servo's twist input.
JOINT_VELOCITIES_COMMAND_TOPIC = 'forward_velocity_controller/commands'
# The topic each command_interface publishes on (force_control.core.command.COMMAND_INTERFACES).
COMMAND_TOPICS = {
    'velocity': COMMAND_TOPIC,
    'position': POSITION_COMMAND_TOPIC,
    'twist': TWIST_COMMAND_TOPIC,
    'joint_positions': POSITION_COMMAND_TOPIC,
    'joint_velocities': JOINT_VELOCITIES_COMMAND_TOPIC,
}
# What sim_arm takes, by its servo_interface: the same topics.
ARM_COMMAND_TOPICS = {name: COMMAND_TOPICS[name] for name in ('joint_positions', 'joint_velocities', 'twist')}
ROBOT_DESCRIPTION_TOPIC = '/robot_description'  # std_msgs/String, transient local (robot_state_publisher's)
DESIRED_WRENCH_TOPIC = '~/desired_wrench'
TARGET_POSE_TOPIC = '~/target_pose'  # geometry_msgs/PoseStamped of the sensor frame, in the base frame
TARGET_TWIST_TOPIC = '~/target_twist'  # geometry_msgs/TwistStamped: the target's velocity, fed forward
# Under sim time only: a task node's word that it has sent every target for a sample (force_control_msgs/TaskSync).
TARGET_SYNC_TOPIC = '~/target_sync'
CONTROLLER_STATE_TOPIC = '~/state'
# normal.tracking's estimate of the surface's normal (geometry_msgs/Vector3Stamped, the arm's base frame).
SURFACE_NORMAL_TOPIC = '~/surface_normal'
DIAGNOSTICS_TOPIC = '/diagnostics'
CLOCK_TOPIC = '/clock'
# A simulated stage's ground truth per sample (force_control_msgs/StageTruth): recorded and
# analysed, never subscribed to by the controller.
GROUND_TRUTH_TOPIC = '~/ground_truth'
STAGE_TRUTH_TYPE = 'force_control_msgs/msg/StageTruth'
ARM_TRUTH_TYPE = 'force_control_msgs/msg/ArmTruth'  # the simulated arm's (sim_arm)

# Reliable, and a writer history deep enough (about a second at 1 kHz) that a subscriber
# which falls behind for a moment - a recorder on a loaded machine - catches up instead of
# losing samples; latest-value readers are unaffected.
DATA_HISTORY_DEPTH = 1000

# Once one side of a DDS match (a writer, or a reader) has matched, the other side follows
# within this long (s). A lockstep stage needs no such wait (it holds its first sample after a
# release until its own writers have matched every reader the graph shows), nor do the tests
# (they wait for an answer from the node: rosgraph.hear_each_other in sim_stage/test); force_bag play,
# which cannot see its readers' side and gets no answer, waits it out, or the first samples
# may be lost.
MATCH_SETTLE_S = 0.5

SAMPLE_ECHO_PREFIX = 'sample_ns='

STATE_FIELDS = (
    'stamp_s',  # the wrench sample's stamp (s)
    't_s',  # reference time: stamp minus the reference's time origin (s)
    'f_d_n',
    'fd_dot_n_per_s',  # the rate the feed-forward used
    'f_n',  # the force the law saw (after tare)
    'df_n',
    'xd_dot_m_per_s',  # the law's velocity (+: pressing harder); the arm's command is made from it
    'command',  # what the arm was sent: m/s (velocity, twist) or m (position)
    'gamma_hat_m_per_n',
    'mode',  # 0 spr, 1 ttc, 2 ttca
    'flags',  # force_control.core.laws FLAG_* bits
    'stop',  # 0 running, else the latched safe-stop reason code
)
STATE_TYPE = 'force_control_msgs/msg/ControllerState'
# The state before force_control_msgs: a Float64MultiArray of these, without 'command'.
LEGACY_STATE_FIELDS = tuple(f for f in STATE_FIELDS if f != 'command')
LEGACY_STATE_TYPE = 'std_msgs/msg/Float64MultiArray'


def sample_echo(stamp_ns: int) -> str:
    """The command label that says which sample (stamp, ns) a command answers."""
    return f'{SAMPLE_ECHO_PREFIX}{stamp_ns}'


def parse_sample_echo(label: str) -> int | None:
    """The echoed sample stamp (ns) of a command label, or None if the label carries none."""
    if not label.startswith(SAMPLE_ECHO_PREFIX):
        return None
    digits = label[len(SAMPLE_ECHO_PREFIX) :]
    if not digits.isdigit():
        return None
    return int(digits)
