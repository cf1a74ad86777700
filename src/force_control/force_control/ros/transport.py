"""How the project's own short-lived processes (``force_param``) join a running graph: their user
data over UDP, not Fast DDS's shared memory, so that no node of the loop ever opens a
shared-memory port for them.

On Jazzy's Fast DDS (2.14) the first send of a process to another participant's shared-memory
port runs that port's health check, which can sleep a third of the *port owner's*
``healthy_check_timeout_ms`` (333 ms) while it holds the sending participant's send lock; every
publish of the sending process waits behind it. A newcomer that announces no shared-memory
locator is never sent to that way: a participant offers shared memory only for the locators it
announces, and config/fastdds_udp_data.xml announces UDP ones only (its
``defaultUnicastLocatorList``, which rmw_fastrtps leaves alone under every discovery range).
doc/ros2_tools.md has the source lines and the measurements. No ROS imports: this only sets the
environment Fast DDS reads when the process makes its first participant.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'  # the XML file Fast DDS loads its default profiles from
UDP_DATA_PROFILE = 'fastdds_udp_data.xml'  # force_control's config/: user data over UDP on this host too


def shipped_profile() -> Path | None:
    """config/fastdds_udp_data.xml where this package is: the source tree's, or an install's
    share/force_control/config (colcon, pip)."""
    for parent in Path(__file__).resolve().parents:
        for candidate in (
            parent / 'config' / UDP_DATA_PROFILE,
            parent / 'share/force_control/config' / UDP_DATA_PROFILE,
        ):
            if candidate.is_file():
                return candidate
    return None


def join_without_shared_memory(environ: MutableMapping[str, str] = os.environ) -> Path | None:
    """Before rclpy.init: this process's participant offers the graph UDP locators only, unless
    the user has chosen a Fast DDS profile of their own (then theirs holds). The profile used,
    or None."""
    if environ.get(PROFILE_ENV):
        return None
    profile = shipped_profile()
    if profile is not None:
        environ[PROFILE_ENV] = str(profile)
    return profile
