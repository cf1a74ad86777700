"""How force_param joins a graph: the shipped UDP-data profile, unless the user chose one."""

from __future__ import annotations

from force_control.ros.transport import PROFILE_ENV, UDP_DATA_PROFILE, join_without_shared_memory, shipped_profile


def test_the_shipped_profile_is_found_and_announces_udp_locators_only() -> None:
    profile = shipped_profile()
    assert profile is not None and profile.name == UDP_DATA_PROFILE
    text = profile.read_text(encoding='utf-8')
    assert 'is_default_profile="true"' in text and '<defaultUnicastLocatorList>' in text and '<udpv4/>' in text
    assert 'SHM' not in text.split('-->')[-1]  # no shared-memory locator among those it announces


def test_a_profile_of_the_users_own_holds() -> None:
    environ = {PROFILE_ENV: '/etc/my_fastdds.xml'}
    assert join_without_shared_memory(environ) is None
    assert environ == {PROFILE_ENV: '/etc/my_fastdds.xml'}
    unset: dict[str, str] = {}
    assert join_without_shared_memory(unset) == shipped_profile()
    assert unset == {PROFILE_ENV: str(shipped_profile())}
    empty = {PROFILE_ENV: ''}  # set but empty is not a choice
    assert join_without_shared_memory(empty) == shipped_profile()
