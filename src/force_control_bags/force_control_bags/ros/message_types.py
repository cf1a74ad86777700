"""The Python message class of a ``pkg/msg/Type`` name another process put in the graph or a bag.

The recorder subscribes, and ``force_bag play`` publishes, with whatever type a peer or a bag
names; that name is untrusted, so only a well-formed message type is looked up, and only as
``<pkg>.msg`` - never an arbitrary module.
"""

from __future__ import annotations

import importlib
import re
from typing import Any

from force_control_bags.format import BagError

MESSAGE_TYPE = re.compile(r'([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)')


def message_class(type_name: str) -> Any:
    """The Python message class of 'pkg/msg/Type'; BagError if the name is not one or that package is not installed."""
    match = MESSAGE_TYPE.fullmatch(type_name)
    if match is None:
        msg = f'{type_name!r} is not a message type name (pkg/msg/Type)'
        raise BagError(msg)
    try:
        return getattr(importlib.import_module(f'{match[1]}.msg'), match[2])
    except (ImportError, AttributeError):
        msg = f'message type {type_name!r} is not installed here'
        raise BagError(msg) from None
