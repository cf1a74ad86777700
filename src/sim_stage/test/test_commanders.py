"""Two commanders on one arm are noticed: each controller latches a safe stop naming the other,
refuses a reset while it is there, and the stage reports both on /diagnostics.

Two controllers started alike on one domain (the same node name, as a second terminal's ``ros2
run`` gives) both published on /velocity_controller/commands and the stage followed both: the
force error went from 0.5 mN to 0.17 N, and nothing said so. Real processes, as users start them.
"""

from __future__ import annotations

import subprocess

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from conftest import CONFIG
from force_control.core.safety import StopReason
from force_control.protocol import STATE_FIELDS
from rosgraph import BIN, Processes, graph

FILES = ('--params-file', str(CONFIG / 'jhu_stage.yaml'), '--params-file', str(CONFIG / 'sine_test.yaml'))
STOP = STATE_FIELDS.index('stop')
COMMANDS = '/velocity_controller/commands'


def test_a_second_controller_stops_both_and_the_stage_reports_two_commanders(procs: Processes) -> None:
    with graph() as g:
        states = g.collect_states('outer_force_controller/state')
        diagnostics = g.collect(DiagnosticArray, '/diagnostics')
        procs.start('sim_stage', *FILES, name='stage')
        first = ('outer_force_controller', *FILES, '-p', 'sensor_timeout_ms:=1000.0')
        procs.start(*first, name='first')
        assert g.spin_until(lambda: len(states) > 300, 90.0), procs.log('first')
        assert all(s[STOP] == 0 for s in states), 'one controller alone runs'
        procs.start(*first, name='second')

        def stopped(name: str) -> bool:
            return f'safe stop: {StopReason.OTHER_COMMANDER.description}' in procs.log(name)

        assert g.spin_until(lambda: stopped('first') and stopped('second'), 60.0), (
            procs.log('first'),
            procs.log('second'),
        )
        assert g.spin_until(lambda: any(s[STOP] == StopReason.OTHER_COMMANDER for s in states[-10:]), 30.0)

        def two_commanders() -> DiagnosticStatus | None:
            # Both named: the graph knows a publisher a moment before its node's name (on a busy
            # machine, for a second or more), and the stage says so meanwhile.
            for array in diagnostics:
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    named = 'not yet named' not in status.message
                    if status.name == 'sim_stage: loop' and values.get('commanders') == '2' and named:
                        return status
            return None

        assert g.spin_until(lambda: two_commanders() is not None, 30.0), 'the stage reports two commanders'
        status = two_commanders()
        assert status is not None and status.level == DiagnosticStatus.WARN
        assert f'2 commanders on {COMMANDS}: /outer_force_controller, /outer_force_controller' in status.message

        reset = subprocess.run(
            [str(BIN / 'force_param'), 'call', '/outer_force_controller/reset', '--timeout', '10'],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert reset.returncode == 1 and 'also publishing on' in reset.stdout + reset.stderr, reset
    for name in ('first', 'second'):
        assert f'/outer_force_controller also publishing on {COMMANDS}' in procs.log(name), procs.log(name)
