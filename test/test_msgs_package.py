"""force_control_msgs, as `make venv` builds it into the venv: the generated Python class, its
constants against the Python sources, its CDR round trip, and the files a bag writer reads."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest

from conftest import REPO
from force_control.core import laws, safety
from force_control_bags import msgdefs

PACKAGE = 'force_control_msgs'
TYPE_NAME = f'{PACKAGE}/msg/ControllerState'
SHARE = Path(sys.prefix) / 'share' / PACKAGE
FIELDS = {
    'header': 'std_msgs/Header',
    't_s': 'double',
    'f_d_n': 'double',
    'fd_dot_n_per_s': 'double',
    'f_n': 'double',
    'df_n': 'double',
    'xd_dot_m_per_s': 'double',
    'command': 'double',
    'gamma_hat_m_per_n': 'double',
    'mode': 'uint8',
    'flags': 'uint32',
    'stop': 'uint8',
}

# Run in a fresh interpreter of the venv, as a node started from a plain shell would be.
PROBE = textwrap.dedent(
    """
    import json
    import re

    from force_control_msgs.msg import ControllerState
    from rclpy.serialization import deserialize_message, serialize_message

    names = [n for n in dir(type(ControllerState)) if re.fullmatch('[A-Z][A-Z0-9_]*', n)]
    message = ControllerState(
        t_s=1.25, f_d_n=0.3, fd_dot_n_per_s=-0.6, f_n=0.31, df_n=0.01, xd_dot_m_per_s=-0.005,
        command=0.0123, gamma_hat_m_per_n=0.0115, mode=ControllerState.MODE_TTCA,
        flags=ControllerState.FLAG_CONTACT | ControllerState.FLAG_LEAD_LIMITED | 0x80000000,
        stop=ControllerState.STOP_OVER_FORCE,
    )
    message.header.stamp.sec, message.header.stamp.nanosec = 1_700_000_000, 999_999_999
    message.header.frame_id = 'ft_sensor'
    data = serialize_message(message)
    print(json.dumps({
        'module': ControllerState.__module__,
        'fields': ControllerState.get_fields_and_field_types(),
        'constants': {n: getattr(ControllerState, n) for n in names},
        'round_trip_equal': deserialize_message(data, ControllerState) == message,
        'cdr_bytes': len(data),
    }))
    """
)


@pytest.fixture(scope='module')
def probe() -> dict[str, Any]:
    """What the generated class reports in a new venv interpreter, with none of the library path or
    ament prefix this process inherited: the rclpy wheels' start-up hook must find the type support."""
    inherited = {'LD_LIBRARY_PATH', '_ROS_WHEELS_BOOTSTRAP_COMPLETE', 'AMENT_PREFIX_PATH', 'PYTHONPATH'}
    run = subprocess.run(
        [str(Path(sys.prefix) / 'bin' / 'python'), '-c', PROBE],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=REPO,
        env={key: value for key, value in os.environ.items() if key not in inherited},
    )
    assert run.returncode == 0, f'{run.stderr}\n(is {PACKAGE} built? `make venv` builds it into {sys.prefix})'
    result: dict[str, Any] = json.loads(run.stdout.splitlines()[-1])
    return result


def test_the_generated_class_imports_from_the_venv_with_the_fields_in_order(probe: dict[str, Any]) -> None:
    assert probe['module'].startswith(f'{PACKAGE}.msg')
    assert list(probe['fields'].items()) == list(FIELDS.items())


def test_the_message_constants_are_the_python_sources_values(probe: dict[str, Any]) -> None:
    flags = {
        name: value for module in (laws, safety) for name, value in vars(module).items() if name.startswith('FLAG_')
    }
    expected = {
        **{f'MODE_{name.upper()}': getattr(laws, name.upper()) for name in laws.CONTROLLERS},
        **flags,
        **{f'STOP_{reason.name}': int(reason) for reason in safety.StopReason},
    }
    assert probe['constants'] == expected


def test_a_serialized_message_deserializes_equal(probe: dict[str, Any]) -> None:
    assert probe['round_trip_equal']
    # The plain CDR layout a raw codec would write: encapsulation 4, stamp 8, frame_id (length 4, text,
    # NUL), padding to 8, the 8 doubles, mode, padding to 4, flags, stop.
    assert probe['cdr_bytes'] == 4 + 8 + 4 + len('ft_sensor') + 1 + 2 + 8 * 8 + 1 + 3 + 4 + 1


def test_the_msg_text_and_type_hash_are_installed_where_bag_writers_look() -> None:
    text = (SHARE / 'msg' / 'ControllerState.msg').read_text(encoding='utf-8')
    assert text == (REPO / 'src' / PACKAGE / 'msg' / 'ControllerState.msg').read_text(encoding='utf-8')
    described = json.loads((SHARE / 'msg' / 'ControllerState.json').read_text(encoding='utf-8'))
    hashes = {entry['type_name']: entry['hash_string'] for entry in described['type_hashes']}
    assert re.fullmatch('RIHS01_[0-9a-f]{64}', hashes[TYPE_NAME])
    assert (Path(sys.prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()

    definition = msgdefs.definition(TYPE_NAME)
    assert definition.type_hash == hashes[TYPE_NAME]
    assert definition.schema_text.startswith(text)
    assert '\nMSG: std_msgs/Header\n' in definition.schema_text
    assert '\nMSG: builtin_interfaces/Time\n' in definition.schema_text


def test_the_package_xml_declares_an_interface_package_that_depends_on_what_its_messages_use() -> None:
    root = ET.parse(REPO / 'src' / PACKAGE / 'package.xml').getroot()

    def texts(tag: str) -> set[str]:
        return {(e.text or '').strip() for e in root.iter(tag)}

    assert root.get('format') == '3' and texts('name') == {PACKAGE}
    assert texts('version') == {ET.parse(REPO / 'src' / 'force_control' / 'package.xml').findtext('version')}
    assert texts('build_type') == {'ament_cmake'} and texts('buildtool_depend') == {'ament_cmake'}
    assert 'rosidl_default_generators' in texts('build_depend')
    assert 'rosidl_default_runtime' in texts('exec_depend')
    assert texts('member_of_group') == {'rosidl_interface_packages'}
    used: set[str] = set()
    for path in (REPO / 'src' / PACKAGE / 'msg').glob('*.msg'):
        used |= {name.split('/')[0] for name in msgdefs.field_types(path.read_text(encoding='utf-8'), PACKAGE)}
    assert 'std_msgs' in used, 'the scan sees the header'
    assert used - {PACKAGE} <= texts('depend'), used
