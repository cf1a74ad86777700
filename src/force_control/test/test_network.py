"""The start-up check that names a node its static peers on other hosts will never reach.

The node's side of it runs in test_two_hosts.py: a node started in a network namespace whose
link is down warns, the nodes of the two-host run do not.
"""

from __future__ import annotations

import shutil
import subprocess

import pytest

from force_control.ros.network import (
    IFF_LOOPBACK,
    IFF_RUNNING,
    IFF_UP,
    Address,
    announced,
    ipv4_addresses,
    remote_peers,
    unreachable_warning,
)

UP_RUNNING = IFF_UP | IFF_RUNNING
LOOPBACK = Address('lo', UP_RUNNING | IFF_LOOPBACK, '127.0.0.1')


def test_getifaddrs_lists_the_ipv4_addresses_ip_lists() -> None:
    if shutil.which('ip') is None:
        pytest.skip('no `ip` (iproute2) to compare with')
    listed = subprocess.run(['ip', '-4', '-o', 'addr', 'show'], capture_output=True, text=True, check=True).stdout
    expected = sorted((line.split()[1], line.split()[3].split('/')[0]) for line in listed.splitlines())
    addresses = ipv4_addresses()
    assert addresses is not None
    assert sorted((a.interface, a.address) for a in addresses) == expected
    assert ('lo', '127.0.0.1') in expected, 'loopback, at least'
    assert all(a.flags & IFF_LOOPBACK for a in addresses if a.interface == 'lo')


def test_only_running_interfaces_other_than_loopback_are_announced() -> None:
    addresses = [
        LOOPBACK,
        Address('eth0', UP_RUNNING, '10.0.0.1'),
        Address('veth1', IFF_UP, '10.0.1.1'),
        Address('eth1', IFF_RUNNING, '10.0.2.1'),
        Address('eth0', UP_RUNNING, '10.0.3.1'),
    ]
    assert announced(addresses) == ['10.0.0.1', '10.0.3.1']
    assert announced([LOOPBACK]) == []


@pytest.mark.parametrize(
    ('peers', 'remote'),
    [
        ('', []),
        ('127.0.0.1;localhost;::1; ;LOCALHOST;127.0.1.1', []),
        ('10.0.0.2', ['10.0.0.2']),
        ('127.0.0.1;10.0.0.2; arm-pc.local ;fe80::1', ['10.0.0.2', 'arm-pc.local', 'fe80::1']),
    ],
)
def test_remote_peers_are_those_not_this_hosts_loopback(peers: str, remote: list[str]) -> None:
    assert remote_peers(peers) == remote


def test_the_warning_names_the_peers_only_when_nothing_but_loopback_is_announced() -> None:
    warning = unreachable_warning('127.0.0.1;10.0.0.2', [LOOPBACK, Address('eth0', IFF_UP, '10.0.0.1')])
    assert warning is not None and 'names 10.0.0.2, but' in warning and '127.0.0.1 only' in warning
    assert unreachable_warning('10.0.0.2', [LOOPBACK, Address('eth0', UP_RUNNING, '10.0.0.1')]) is None
    assert unreachable_warning('10.0.0.2', None) is None, 'unknown: nothing to say'
    assert unreachable_warning('127.0.0.1', [LOOPBACK]) is None, 'peers on this host reach it over loopback'
    assert unreachable_warning('', [LOOPBACK]) is None
