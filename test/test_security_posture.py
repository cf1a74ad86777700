"""Nothing read from disk or the network is unpickled, evaluated or loaded as unsafe YAML, and
the recorder imports only well-formed message packages a peer names."""

from __future__ import annotations

import re

import pytest

from conftest import REPO
from force_control_bags.format import BagError
from force_control_bags.ros.message_types import message_class

SOURCES = sorted((REPO / 'src').rglob('*.py')) + sorted((REPO / 'bench').glob('*.py'))
FORBIDDEN = re.compile(
    r'\b(pickle|marshal|shelve|dill)\b|\b(eval|exec|__import__)\(|'
    r'yaml\.(load|unsafe_load|full_load|load_all)\(|yaml\.(Unsafe|Full)?Loader\b'
)


def test_no_unpickling_no_eval_and_only_safe_yaml_in_the_sources() -> None:
    assert len(SOURCES) > 30
    hits = [
        f'{path.relative_to(REPO)}:{n}: {line.strip()}'
        for path in SOURCES
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if FORBIDDEN.search(line)
    ]
    assert hits == []


@pytest.mark.parametrize(
    'name',
    [
        'os/path/join',
        'subprocess/msg/Popen ',
        'std_msgs/srv/Trigger',
        '../x/msg/Y',
        'std_msgs/msg/float64',
        'a/msg/B/C',
    ],
)
def test_the_recorder_refuses_a_type_name_that_is_not_a_message_type(name: str) -> None:
    with pytest.raises(BagError, match='is not a message type name'):
        message_class(name)
