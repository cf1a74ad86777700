"""Corrupt, truncated and foreign bags fed to every force_bag verb: an answer, never a traceback.

A valid bag of the graph's topics is written once; hypothesis then damages copies of it -
the MCAP truncated, bytes overwritten, spans deleted, metadata.yaml damaged or replaced by
any YAML document, the data file swapped for a foreign MCAP or for noise - and runs
``info``, ``analyse --json``, ``compare`` and ``reindex`` on each, in this process, under a
time limit. Each verb must finish with status 0 or with status 2 and one line on stderr;
any exception, or a verb that runs over its limit, fails. ``play`` (a ROS process) gets the
typical damages as a real subprocess.
"""

from __future__ import annotations

import contextlib
import io
import math
import shutil
import signal
import subprocess
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import Writer

from force_control.params import CONTROLLER_PARAMS
from force_control.protocol import STATE_FIELDS, STATE_TYPE, sample_echo
from force_control.ros.wire import ControllerStateEncoder, JointStateEncoder, WrenchEncoder, encode_float64_array
from force_control_bags import bag_cli as cli_bag
from force_control_bags.format import qos_profile
from force_control_bags.writer import BagWriter
from rosgraph import BIN
from sim_stage.params import STAGE_PARAMS

SAMPLES = 2000
VERB_LIMIT_S = 30  # a verb on a 2000-sample bag takes well under a second
TOPICS = {
    '/force_torque_sensor_broadcaster/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/velocity_controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/outer_force_controller/state': STATE_TYPE,
}


def write_valid_bag(directory: Path) -> Path:
    """A bag shaped like the graph's: TTCA tracking a 0.5 Hz sine with a small error."""
    writer = BagWriter(directory, chunk_size=16 * 1024)
    for topic, type_name in TOPICS.items():
        writer.add_topic(topic, type_name, [qos_profile()])
    wrench, joint = WrenchEncoder('ft_sensor'), JointStateEncoder('axis')
    state = ControllerStateEncoder('ft_sensor')
    start = 10**18
    for i in range(SAMPLES):
        stamp, t = start + i * 1_000_000, i / 1000
        desired = 0.3 + 0.2 * math.sin(math.pi * t)
        force = desired + 0.002 * math.sin(7 * t)
        command = 0.001 * math.cos(math.pi * t)
        fields = dict.fromkeys(STATE_FIELDS, 0.0) | {
            'stamp_s': stamp / 1e9,
            't_s': t,
            'f_d_n': desired,
            'fd_dot_n_per_s': 0.2 * math.pi * math.cos(math.pi * t),
            'f_n': force,
            'df_n': force - desired,
            'xd_dot_m_per_s': command,
            'gamma_hat_m_per_n': 1 / 86.9,
            'mode': 2.0,
            'flags': 1.0,
        }
        writer.write('/force_torque_sensor_broadcaster/wrench', wrench.encode(stamp, force), stamp, stamp)
        writer.write('/joint_states', joint.encode(stamp, 0.003 + force / 86.9, command, 0.0), stamp, stamp)
        writer.write(
            '/velocity_controller/commands',
            encode_float64_array(sample_echo(stamp), [command]),
            stamp + 300_000,
            stamp + 300_000,
        )
        writer.write(
            '/outer_force_controller/state',
            state.encode(stamp, [fields[f] for f in STATE_FIELDS]),
            stamp + 300_000,
            stamp + 300_000,
        )
    for node, table in (('outer_force_controller', CONTROLLER_PARAMS), ('sim_stage', STAGE_PARAMS)):
        text = yaml.safe_dump({spec.name: spec.default for spec in table})  # the defaults: TTCA on this sine
        writer.set_custom_data(f'parameters/{node}', text)
        writer.add_metadata(f'parameters/{node}', {'yaml': text})
    writer.close()
    return directory


@pytest.fixture(scope='module')
def valid_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_valid_bag(tmp_path_factory.mktemp('fuzz') / 'run')


class HungError(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    def expire(signum: int, frame: FrameType | None) -> None:
        raise HungError(f'ran over {seconds} s')

    previous = signal.signal(signal.SIGALRM, expire)
    # The same timer as the test's own timeout (pytest-timeout): its time left is set back after.
    outer_s, _ = signal.setitimer(signal.ITIMER_REAL, seconds)
    started = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if outer_s:
            signal.setitimer(signal.ITIMER_REAL, max(outer_s - (time.monotonic() - started), 0.001))


def force_bag(*args: str) -> tuple[int, str]:
    """Run force_bag in this process: its exit status and stderr."""
    stderr = io.StringIO()
    with time_limit(VERB_LIMIT_S), contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        status = cli_bag.main(list(args))
    return status, stderr.getvalue()


def assert_every_verb_answers(bag: Path, scratch: Path) -> None:
    for verb in (['info', str(bag)], ['analyse', '--json', str(bag)], ['compare', str(bag)]):
        status, err = force_bag(*verb)
        assert status in (0, 2), f'{verb}: status {status}: {err}'
        if status == 2:
            assert len(err.strip().splitlines()) == 1 and err.startswith('force_bag: error: '), f'{verb}: {err!r}'
    copy = fresh_copy(bag, scratch)
    status, err = force_bag('reindex', str(copy))
    assert status in (0, 2), f'reindex: status {status}: {err}'
    if status == 0:  # a reindexed bag is a bag again
        assert force_bag('info', str(copy))[0] == 0
    shutil.rmtree(copy)


def damage(data: st.DataObject, original: bytes) -> bytes:
    how = data.draw(st.sampled_from(['truncate', 'overwrite', 'delete', 'flip']), label='how')
    at = data.draw(st.integers(0, len(original) - 1), label='at')
    if how == 'truncate':
        return original[:at]
    if how == 'overwrite':
        return original[:at] + data.draw(st.binary(min_size=1, max_size=64)) + original[at + 64 :]
    if how == 'delete':
        return original[:at] + original[at + data.draw(st.integers(1, 4096)) :]
    flipped = bytearray(original)
    for position in data.draw(st.lists(st.integers(0, len(original) - 1), min_size=1, max_size=8)):
        flipped[position] ^= 0xFF
    return bytes(flipped)


FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)


def fresh_copy(valid_bag: Path, scratch: Path) -> Path:
    copy = scratch / f'run_{uuid.uuid4().hex}'
    shutil.copytree(valid_bag, copy)
    return copy


@FUZZ
@given(data=st.data())
def test_a_damaged_mcap_gets_an_answer_from_every_verb(valid_bag: Path, tmp_path: Path, data: st.DataObject) -> None:
    bag = fresh_copy(valid_bag, tmp_path)
    mcap = bag / 'run_0.mcap'
    mcap.write_bytes(damage(data, mcap.read_bytes()))
    assert_every_verb_answers(bag, tmp_path)
    shutil.rmtree(bag)


scalars = st.one_of(st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.floats(), st.text(max_size=10))
trees = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=10,
)


def shuffled_metadata(data: st.DataObject, original: dict[str, Any]) -> Any:
    """The bag's metadata with some of its values replaced by arbitrary YAML values."""
    info = dict(original['rosbag2_bagfile_information'])
    for key in data.draw(st.lists(st.sampled_from(sorted(info)), max_size=3, unique=True), label='replaced'):
        info[key] = data.draw(trees, label=key)
    topics = info.get('topics_with_message_count')
    if isinstance(topics, list) and topics and data.draw(st.booleans(), label='damage a topic'):
        topics = list(topics)
        topics[0] = data.draw(trees | st.fixed_dictionaries({'topic_metadata': trees, 'message_count': scalars}))
        info['topics_with_message_count'] = topics
    return {'rosbag2_bagfile_information': info}


@FUZZ
@given(data=st.data())
def test_damaged_metadata_gets_an_answer_from_every_verb(valid_bag: Path, tmp_path: Path, data: st.DataObject) -> None:
    bag = fresh_copy(valid_bag, tmp_path)
    metadata = bag / 'metadata.yaml'
    original = metadata.read_bytes()
    how = data.draw(st.sampled_from(['bytes', 'values', 'document']), label='metadata')
    if how == 'bytes':
        metadata.write_bytes(damage(data, original))
    elif how == 'values':
        metadata.write_text(yaml.safe_dump(shuffled_metadata(data, yaml.safe_load(original))), encoding='utf-8')
    else:
        metadata.write_text(yaml.safe_dump(data.draw(trees, label='document')), encoding='utf-8')
    assert_every_verb_answers(bag, tmp_path)
    shutil.rmtree(bag)


def foreign_mcap(path: Path) -> None:
    """An MCAP of another world: JSON messages under a jsonschema, no rosbag2 metadata."""
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='', library='not-rosbag2')
        schema = writer.register_schema('Pose', 'jsonschema', b'{"type": "object"}')
        channel = writer.register_channel('/outer_force_controller/state', 'json', schema)
        for i in range(100):
            writer.add_message(channel, log_time=i, publish_time=i, data=b'{"x": %d}' % i)
        writer.finish()  # type: ignore[no-untyped-call, unused-ignore]


@pytest.mark.parametrize('kind', ['foreign_mcap', 'noise', 'empty', 'directory', 'sqlite3'])
def test_a_foreign_data_file_gets_an_answer_from_every_verb(valid_bag: Path, tmp_path: Path, kind: str) -> None:
    bag = fresh_copy(valid_bag, tmp_path)
    mcap = bag / 'run_0.mcap'
    if kind == 'foreign_mcap':
        foreign_mcap(mcap)
    elif kind == 'noise':
        mcap.write_bytes(bytes(range(256)) * 64)
    elif kind == 'empty':
        mcap.write_bytes(b'')
    elif kind == 'directory':
        mcap.unlink()
        mcap.mkdir()
    else:
        metadata = bag / 'metadata.yaml'
        metadata.write_text(metadata.read_text().replace('storage_identifier: mcap', 'storage_identifier: sqlite3'))
    assert_every_verb_answers(bag, tmp_path)


@pytest.mark.parametrize('kind', ['truncated', 'flipped', 'foreign', 'no_metadata'])
def test_play_answers_a_damaged_bag_in_one_line(valid_bag: Path, tmp_path: Path, kind: str) -> None:
    bag = fresh_copy(valid_bag, tmp_path)
    mcap = bag / 'run_0.mcap'
    original = mcap.read_bytes()
    if kind == 'truncated':
        mcap.write_bytes(original[: len(original) // 3])
    elif kind == 'flipped':
        mcap.write_bytes(original[:5000] + bytes(b ^ 0xFF for b in original[5000:5100]) + original[5100:])
    elif kind == 'foreign':
        foreign_mcap(mcap)
    else:
        (bag / 'metadata.yaml').unlink()
    result = subprocess.run(
        [str(BIN / 'force_bag'), 'play', str(bag), '--rate', '100'],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        start_new_session=True,
    )
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith('force_bag: error: ')
