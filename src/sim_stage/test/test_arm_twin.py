"""The arm's offline twin is the lockstep graph: sim_arm and outer_force_controller in their own
processes and sim_stage.arm.offline.simulate_arm in this one, on each arm interface, agree on
every controlled sample to 1e-9 (bit for bit, here), and the twin alone tracks the sine."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from force_control.config import CONTROLLER
from force_control.core.chain import Chain
from force_control.core.controller import ControllerConfig
from force_control.core.laws import FLAG_CONTACT
from force_control.core.metrics import estimate_metrics, seen_compliance, steady_window
from force_control.pose_path_params import POSE_PATH
from force_control.protocol import STATE_FIELDS
from rosgraph import Processes, graph, processes, write_params
from sim_stage.arm.arm import Arm, ArmConfig
from sim_stage.arm.offline import simulate_arm
from sim_stage.arm.params import ARM
from sim_stage.experiments.spec import load_experiment

SECONDS = 2.0  # 1000 samples at 500 Hz
RATE_HZ = 500.0
# The twist interface: along -z of tool0 (the tool's approach), which sim_arm takes in tool0.
TWIST = {'twist.frame_id': 'tool0', 'twist.axis': [0.0, 0.0, -1.0]}
STAMP = STATE_FIELDS.index('stamp_s')


def consecutive(states: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The graph's state rows and their sample indices, checked to run from sample 0 with none missed."""
    rows = np.array(states)
    index = np.round(rows[:, STAMP] * RATE_HZ).astype(int)
    assert index[0] == 0 and np.array_equal(np.diff(index), np.ones(len(index) - 1, dtype=int))
    return rows, index


def assert_the_twin(graph_rows: np.ndarray, offline: np.ndarray) -> None:
    """The graph's rows are the twin's on every sample: within 1e-9, then to the bit."""
    assert np.allclose(graph_rows, offline, rtol=0.0, atol=1e-9), np.abs(graph_rows - offline).max(axis=0)
    assert np.array_equal(graph_rows, offline)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Processes]:
    with processes(tmp_path) as group:
        yield group


def controller_values(interface: str) -> dict[str, object]:
    """config/arm_joint_positions.yaml's values on ``interface``, with TTCA adapting."""
    document = yaml.safe_load((CONFIG / 'arm_joint_positions.yaml').read_text(encoding='utf-8'))
    values = dict(document['outer_force_controller']['ros__parameters'])
    values.update({'command_interface': interface, 'controller': 'ttca', **(TWIST if interface == 'twist' else {})})
    return values


@pytest.mark.parametrize('interface', ['joint_positions', 'joint_velocities', 'twist'])
def test_lockstep_is_the_offline_twin_on_every_sample(procs: Processes, tmp_path: Path, interface: str) -> None:
    values = controller_values(interface)
    params = write_params(tmp_path / 'controller.yaml', {'outer_force_controller': values})
    with graph() as g:
        # The controller first, matched with this reader before the arm starts: a lockstep loop
        # runs ahead of a reader still being discovered.
        states = g.collect_states()
        procs.start(
            'outer_force_controller', '--params-file', str(params), '-p', 'use_sim_time:=true', name='controller'
        )
        assert g.spin_until(g.collectors_matched, 60.0), procs.log('controller')
        procs.start(
            'sim_arm', '-p', 'mode:=lockstep', '-p', f'servo_interface:={interface}',
            '-p', 'wait_for_controller_s:=60.0', name='arm',
        )  # fmt: skip
        assert g.spin_until(lambda: len(states) >= SECONDS * RATE_HZ, 300.0), procs.log('controller')
    graph_rows, index = consecutive(states)
    # As long as the graph ran (the probe heard more than it waited for).
    twin = simulate_arm(ARM.build({'servo_interface': interface}), CONTROLLER.build(values), (index[-1] + 1) / RATE_HZ)
    assert_the_twin(graph_rows, twin.states[index])
    # Pressing: the contact force follows the sine from 10 N, TTCA's estimate moving off its start.
    settled = twin.t_s > 1.0
    assert np.sqrt(np.nanmean(twin.field('df_n')[settled] ** 2)) < 0.5
    assert twin.field('gamma_hat_m_per_n')[-1] != values['gamma_hat_initial']


# MoveIt Servo's case: the whole twist of tool0, in tool0, from the kinematics.
FOLLOWING_TWIST = {'twist.frame_id': 'tool0', 'twist.follow_targets': True}


@pytest.mark.parametrize('interface', ['joint_positions', 'twist'])
def test_lockstep_with_pose_path_is_the_offline_twin_on_every_sample(
    procs: Processes, tmp_path: Path, interface: str
) -> None:
    """With the task node pose_path as a third process, streaming a line at its own 100 Hz: the
    twin runs the same PathStream, and the two agree on every sample, before, while and after
    the tool slides (pose_path ticks on the samples under sim time and says so on
    ~/target_sync, which the controller waits for). On the joint interfaces, and on the twist
    interface following the target (twist.follow_targets: the whole twist, as MoveIt Servo takes it)."""
    values = {**controller_values(interface), **(FOLLOWING_TWIST if interface == 'twist' else {})}
    task = {'path.length_m': 0.01, 'settle_s': 0.2, 'rate_hz': 100.0}
    params = write_params(tmp_path / 'graph.yaml', {'outer_force_controller': values, 'pose_path': task})
    with graph() as g:
        states = g.collect_states()
        procs.start(
            'outer_force_controller', '--params-file', str(params), '-p', 'use_sim_time:=true', name='controller'
        )
        procs.start('pose_path', '--params-file', str(params), '-p', 'use_sim_time:=true', name='path')

        def listening() -> bool:
            readers = g.probe.get_subscriptions_info_by_topic('/outer_force_controller/state')
            return g.collectors_matched() and 'pose_path' in {r.node_name for r in readers}

        assert g.spin_until(listening, 60.0), procs.log('path')
        procs.start(
            'sim_arm', '-p', 'mode:=lockstep', '-p', f'servo_interface:={interface}',
            '-p', 'wait_for_controller_s:=60.0', name='arm',
        )  # fmt: skip
        assert g.spin_until(lambda: 'the path is done' in procs.log('path'), 300.0), procs.log('path')
        g.spin_for(0.5)
    graph_rows, index = consecutive(states)
    stream = POSE_PATH.build(task).stream()
    twin = simulate_arm(
        ARM.build({'servo_interface': interface}), CONTROLLER.build(values), (index[-1] + 1) / RATE_HZ,
        stream=stream,
    )  # fmt: skip
    assert stream.began_ns is not None and stream.done_ns is not None  # the whole line, within the run
    assert_the_twin(graph_rows, twin.states[index])
    # It slid: the tip went the line's length out along x and came back.
    travel = twin.tip_m[:, 0] - twin.tip_m[stream.began_ns // round(1e9 / RATE_HZ), 0]
    assert travel.max() == pytest.approx(0.01, abs=1e-3)
    assert 'target sync' not in procs.log('controller')
    assert not twin.field('stop').any()


def experiment_case(name: str, case: str) -> tuple[ArmConfig, ControllerConfig]:
    """The arm and controller of ``case`` of config/experiments/``name``.yaml."""
    experiment = load_experiment(name, CONFIG)
    (found,) = (c for c in experiment.cases() if c.name == case)
    return experiment.arm_configs(found)


def test_ttcas_estimate_on_the_arm_is_the_compliance_in_series_not_the_plates() -> None:
    """On an arm the law's motion reaches the surface through the joint servos, which yield under
    the force too: TTCA estimates the compliance its motion meets (the law's integrated velocity
    against the force), the plate's (1e-4 m/N and the ball's contact in series: the tip's travel
    against the spring's force) plus a share of the arm's own - less than the servos' stiffness alone would give at the tool
    (J K_p^-1 J^T, 4.47e-5 m/N along the axis at home), since the Cartesian hold corrects the
    tool's off-axis deflection and the contact's friction holds the tip."""
    config, controller = experiment_case('arm_compliance', 'hold2')
    twin = simulate_arm(config, controller, 6.0)
    arm = Arm(config)
    stiffness = np.array([arm.model.actuator_gainprm[i, 0] for i in arm.at.position_actuators])
    chain = Chain(config.urdf, 'base_link', 'tool_tip')
    chain.update(np.array(config.model.home_rad))
    along = chain.jacobian[2]  # the tip's z (the force axis at home) per joint
    servos = float(along @ (along / stiffness))
    assert servos == pytest.approx(4.47e-5, rel=0.01)
    rows = np.isfinite(twin.field('stamp_s'))  # the controlled samples
    t, ref = twin.field('t_s')[rows], controller.reference
    window = steady_window(t, ref)
    travel = -(twin.tip_m[:, 2] - twin.tip_m[0, 2])  # into the plate
    plate = np.polyfit(twin.spring_force_n[rows][window], travel[rows][window], 1)[0]
    # The plate's spring and, in series, the ball's contact: 2.2e-6 m/N measured (22 um at 10 N).
    contact = plate - 1.0 / config.model.plate_stiffness_n_per_m
    assert 0.0 < contact < 0.05 / config.model.plate_stiffness_n_per_m
    estimate = estimate_metrics(t, twin.field('gamma_hat_m_per_n')[rows], ref).steady_mean_m_per_n
    seen = seen_compliance(t, twin.field('xd_dot_m_per_s')[rows], twin.field('f_n')[rows], ref)
    # Measured 1.21e-4: 41 % of the servos' share (87 % with the pyramidal cones' softer friction:
    # the ball's friction now holds the tip sideways, as the Cartesian hold does).
    assert plate + 0.25 * servos < seen < plate + servos
    assert estimate == pytest.approx(seen, rel=0.05)  # measured 0.45 % apart


@pytest.mark.parametrize('interface', ['joint_positions', 'joint_velocities'])
def test_on_a_wall_the_same_parameters_press_along_the_walls_normal(interface: str) -> None:
    """The force axis is the sensor's, carried to the base by the kinematics: the table's
    parameters press on a wall unchanged (the axis is then -x of the base, not z)."""
    twin = simulate_arm(*experiment_case('arm_wall', f'ttc_via_{interface}'), 4.0)
    settled = twin.t_s > 1.5
    assert np.sqrt(np.nanmean(twin.field('df_n')[settled] ** 2)) < 0.5
    assert not twin.field('stop').any()
    # The plate's spring holds what the sensor reads, and the tip moved into the wall (-x), not down.
    assert abs(twin.spring_force_n[-1] - twin.field('f_n')[-1]) < 1.0
    assert twin.tip_m[-1, 0] < twin.tip_m[0, 0] - 5e-4 and abs(twin.tip_m[-1, 2] - twin.tip_m[0, 2]) < 2e-4


def test_an_approach_from_free_space_switches_to_contact_without_overshoot() -> None:
    """config/experiments/arm_approach.yaml: the plate 22 mm below the tip. The law approaches at
    k_f (f_d - 0), the contact flag sets on the first reading over contact_threshold_n, and the
    force never passes the sine's peak. The tool lands at 27 mm/s: the first reading is the
    impact's (8 N, the tool's 0.2 kg stopping on a stiff contact; read half a millisecond after
    the joints, as before each sample was one instant, it was 11 N). TTCA does not adapt on the
    landing (the contact's feed-forward blend): with the arm's gamma_min (4e-6) its estimate
    dipped to a fifth of the compliance there and the tool bounced off four times in 50 ms. Now
    one sample, 68 ms after the landing, opens the contact (0.3 N, the next 11.5 N: measured),
    the flag with it."""
    config, controller = experiment_case('arm_approach', 'ttca')
    twin = simulate_arm(config, controller, 3.0)
    force, contact = twin.field('f_n'), (twin.field('flags').astype(int) & FLAG_CONTACT) > 0
    first = int(np.argmax(force > controller.law.contact_threshold_n))
    assert 0.5 < twin.t_s[first] < 1.0  # 22 mm at about 25 mm/s
    assert not contact[:first].any() and contact[first] and contact[first + 50 :].all()
    assert (~contact[first:]).sum() <= 1
    assert np.nanmax(force) < 15.0 + 0.5  # the sine's peak (10 + 5 N) and the noise, no impact


def test_the_turns_force_peak_is_the_servos_compliance_coupling_the_frictions_reversal() -> None:
    """arm_sliding's TTCA at 20 mm/s, where the line turns back: the friction on the tip swings
    by 2 mu f_d = 6 N along the path while the tip stands (stuck), and the joint servos'
    compliance at the tip (J K^-1 J^T, its normal-tangential term) turns that into a push along
    the normal, uncorrected k C_nt / (1 + k C_nn) of it (k: the plate and the contact in series).
    The force loop takes it up with the time constant c / k_f (c: the compliance the law's
    motion meets: at least the plate's, at most the plate's and the servos' in series) while the
    friction turns over. Driven by the friction as it turned, that loop predicts the peak the
    twin gives: 1.03 to 1.24 N against 1.08 N measured (10.8 % of f_d)."""
    experiment = load_experiment('arm_sliding', CONFIG)
    (case,) = (c for c in experiment.cases() if c.name == 'controllerttca_v0.02')
    config, controller = experiment.arm_configs(case)
    stream = experiment.task_config(case).stream()
    twin = simulate_arm(config, controller, 6.4, stream=stream)
    assert stream.began_ns is not None
    dt = config.dt_s
    friction = twin.contact[:, 4]  # along x, the line's direction, on the tool
    after = np.arange(len(friction)) * dt > stream.began_ns / 1e9 + 1.0
    turn = int(np.argmax(after & (friction > 0)))  # the friction reverses where the line turns back
    rows = slice(turn - round(0.2 / dt), turn + round(0.3 / dt))
    swing = friction[rows] - friction[rows][0]
    assert swing[-1] == pytest.approx(2 * config.model.friction * 10.0, rel=0.05)
    arm = Arm(config)
    stiffness = np.array([arm.model.actuator_gainprm[i, 0] for i in arm.at.position_actuators])
    chain = Chain(config.urdf, 'base_link', 'tool_tip')
    chain.update(twin.joints_rad[turn])
    compliance = chain.jacobian[:3] @ np.diag(1 / stiffness) @ chain.jacobian[:3].T
    tangential, normal = compliance[2, 0], compliance[2, 2]  # the plate's normal is the base's z
    plate = 1 / config.model.plate_stiffness_n_per_m + 2.2e-6  # the ball's contact (test above)
    coupling = -tangential / plate / (1 + normal / plate)
    assert coupling == pytest.approx(0.35, abs=0.02)  # 2.07 N of normal force for the 6 N

    def predicted(seen: float) -> float:
        tau, error, peak = seen / controller.law.k_f, 0.0, 0.0
        for step in np.diff(coupling * swing):
            error += step - error * dt / tau
            peak = max(peak, error)
        return peak

    measured = float(np.nanmax(twin.field('df_n')[rows]))
    assert predicted(plate) < measured < predicted(plate + normal), (predicted(plate), measured)
    assert measured == pytest.approx(1.08, abs=0.05)
