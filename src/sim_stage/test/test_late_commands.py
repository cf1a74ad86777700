"""A late joint-position command in real time: sim_arm in its own process does what UR's driver
does with a missing set-point (continues the path), so a command a tick or three ticks late
moves the flange force by what that delay does to the set-point path, and no more.

A commander in the test presses the tool down onto the plate at a constant 2 mm/s through
``forward_position_controller/commands``, each command the set-point for the next sample. Twice
it holds its answers back (to one sample for a tick, to three for three ticks) and then sends
them bunched, as a controller that stalled does. The arm's ground truth says what its servos
held at every sample and the true force on the tool.

The physics of the delay: a set-point path off the commanded one by dq moves the force by at
most about twice (a second-order system's overshoot) the plate's stiffness times J dq at the
tool. Continuing a constant-velocity path is exact, so the path - and the force - must not
move: the force's sample-to-sample curvature inside the delays stays within the run's own
elsewhere. Holding the set-point and feeding the catch-up forward (a05dc4d) moved it by several
newtons. The arm coasts up to ``extrapolate_ticks`` (raised here to a second, the command
timeout) through whatever lateness the loaded machine adds, which leaves a constant-velocity
path exact as well.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from force_control import protocol
from force_control_msgs.msg import ArmTruth
from rosgraph import RELIABLE, Processes, graph, processes
from sim_stage.arm.arm import Arm
from sim_stage.arm.model import HOME_RAD
from sim_stage.arm.params import ARM

# 100 Hz, not the arm's 500: the commander is Python in the test's process, beside the other
# tests, and must keep up for the run to show only the delays it makes (coasting is per tick, at
# any rate).
RATE_HZ = 100
DT_NS = 1_000_000_000 // RATE_HZ
SPEED = np.array([0.0, 0.0, -0.002, 0.0, 0.0, 0.0])  # 2 mm/s down, the base frame
DELAYS = {250: 1, 400: 3}  # the sample (counted from the first answered) whose answer is late, and by how many ticks
SAMPLES = 500
SETTLED = 50


def stamp_of(header: object) -> int:
    stamp = header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class RampCommander(Node):
    """Answers each wrench with the set-point of a constant joint-velocity ramp from home, some answers late."""

    def __init__(self, context: object, rates: np.ndarray) -> None:
        super().__init__('ramp_commander', context=context)
        self._rates = rates
        self.pub = self.create_publisher(Float64MultiArray, protocol.POSITION_COMMAND_TOPIC, RELIABLE)
        self.create_subscription(WrenchStamped, protocol.WRENCH_TOPIC, self._answer, RELIABLE)
        self.first_ns: int | None = None
        self.answered = 0
        self._withheld: list[Float64MultiArray] = []
        self._release_at: int | None = None

    def setpoint(self, stamp_ns: int) -> np.ndarray:
        """The ramp's set-point for the sample after the one stamped ``stamp_ns``."""
        assert self.first_ns is not None
        return np.array(HOME_RAD) + self._rates * ((stamp_ns - self.first_ns + DT_NS) / 1e9)

    def _answer(self, wrench: WrenchStamped) -> None:
        stamp = stamp_of(wrench.header)
        if self.first_ns is None:
            self.first_ns = stamp
        n = (stamp - self.first_ns) // DT_NS
        msg = Float64MultiArray(data=[float(v) for v in self.setpoint(stamp)])
        msg.layout.dim = [MultiArrayDimension(label=protocol.sample_echo(stamp), size=6, stride=6)]
        if n in DELAYS:
            self._release_at = n + DELAYS[n]
        if self._release_at is not None and n < self._release_at:
            self._withheld.append(msg)
        else:
            for late in self._withheld:
                self.pub.publish(late)
            self._withheld.clear()
            self._release_at = None
            self.pub.publish(msg)
        self.answered += 1


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Processes]:
    with processes(tmp_path) as group:
        yield group


def test_a_joint_command_late_by_one_or_three_ticks_moves_the_force_only_as_its_set_point_path(
    procs: Processes,
) -> None:
    rates = Arm(ARM.build({})).joint_velocities_for(SPEED)
    procs.start(
        'sim_arm', '-p', f'rate_hz:={RATE_HZ:.1f}', '-p', 'command_timeout_ms:=1000.0', '-p', 'extrapolate_ticks:=100',
        name='arm',
    )  # fmt: skip
    with graph() as g:
        truths = g.collect(ArmTruth, '/sim_arm/ground_truth')
        diagnostics = g.collect(DiagnosticArray, protocol.DIAGNOSTICS_TOPIC)
        commander = g.add(RampCommander(g.context, rates))
        assert g.spin_until(lambda: commander.answered >= SAMPLES, 120.0), procs.log('arm')
        g.spin_for(1.5)  # the arm's next diagnostics
    assert commander.first_ns is not None
    by_index = {
        (stamp_of(t.header) - commander.first_ns) // DT_NS: t
        for t in truths
        if stamp_of(t.header) >= commander.first_ns
    }
    # From the 50th sample on (the first answers meet a graph still starting: the arm holds home).
    indices = np.array(sorted(i for i in by_index if SETTLED <= i < SAMPLES))
    assert len(indices) > 0.9 * (SAMPLES - SETTLED), f'{len(indices)} truths of {SAMPLES - SETTLED}'
    # The servos held the ramp's set-point at every sample, through the delays and whatever else
    # came late: the path did not move (the set-point of sample n is the answer to n - 1).
    held = np.array([by_index[i].joint_setpoints_rad for i in indices])
    commanded = np.array([commander.setpoint(commander.first_ns + (i - 1) * DT_NS) for i in indices])
    off = indices[np.abs(held - commanded).max(axis=1) >= 1e-9]
    assert len(off) == 0, f'the set-point left the ramp at samples {off.tolist()}'
    # So the force moved by nothing the delays did: inside each, its curvature is the run's own.
    force = np.array([-by_index[i].contact_force_n.z for i in indices])
    assert force[-1] > 10.0, 'the tool is pressing on the plate'
    contiguous = np.diff(indices) == 1
    curvature = np.full(len(indices), np.nan)
    inner = contiguous[:-1] & contiguous[1:]
    curvature[1:-1][inner] = np.abs(np.diff(force, 2))[inner]
    windows = np.zeros(len(indices), dtype=bool)
    for start, ticks in DELAYS.items():
        windows |= (indices >= start) & (indices <= start + ticks + 10)
    in_contact = force > 1.0
    elsewhere = np.nanmax(curvature[in_contact & ~windows])
    during = np.nanmax(curvature[in_contact & windows])
    assert during <= 2.0 * elsewhere + 0.01, f'{during:.4f} N inside the delays, {elsewhere:.4f} N elsewhere'
    coasted = [float(v.value) for d in diagnostics for s in d.status for v in s.values if v.key == 'coasted_ticks']
    assert max(coasted, default=0.0) >= sum(DELAYS.values()), 'the arm saw the commands late and coasted'
