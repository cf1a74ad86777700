"""Can the DDS peers a node is told of (ROS_STATIC_PEERS) reach it? A start-up check.

Fast DDS lists the host's IPv4 addresses once, when a node's participant is made
(getifaddrs(3)), and leaves out those of interfaces that are not running. A node started
before the network is up therefore announces 127.0.0.1 only, and a peer on another host sends
everything to its own loopback: the two never match, and nothing says why. This names that
case when the node starts. No ROS imports.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import ipaddress
import socket
import sys
from collections.abc import Iterable, Sequence
from typing import NamedTuple

IFF_UP, IFF_LOOPBACK, IFF_RUNNING = 0x1, 0x8, 0x40  # <net/if.h>


class Address(NamedTuple):
    """One IPv4 address of an interface, as getifaddrs(3) lists it."""

    interface: str
    flags: int
    address: str


class _SockAddr(ctypes.Structure):
    _fields_ = [('sa_family', ctypes.c_ushort), ('sa_data', ctypes.c_ubyte * 14)]


class _IfAddrs(ctypes.Structure):
    pass


_IfAddrs._fields_ = [
    ('ifa_next', ctypes.POINTER(_IfAddrs)),
    ('ifa_name', ctypes.c_char_p),
    ('ifa_flags', ctypes.c_uint),
    ('ifa_addr', ctypes.POINTER(_SockAddr)),
    ('ifa_netmask', ctypes.POINTER(_SockAddr)),
    ('ifa_ifu', ctypes.POINTER(_SockAddr)),
    ('ifa_data', ctypes.c_void_p),
]


def ipv4_addresses() -> list[Address] | None:
    """Every IPv4 address of this host's interfaces with their flags; None where that is unknown
    (not Linux, no getifaddrs)."""
    if sys.platform != 'linux':
        return None  # struct sockaddr is laid out differently elsewhere
    libc = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True)
    head = ctypes.POINTER(_IfAddrs)()
    if libc.getifaddrs(ctypes.byref(head)) != 0:
        return None
    addresses = []
    try:
        entry = head
        while entry:
            item = entry.contents
            if item.ifa_addr and item.ifa_addr.contents.sa_family == socket.AF_INET:
                # sockaddr_in: the family, a 2-byte port, then the 4-byte address.
                address = socket.inet_ntoa(bytes(item.ifa_addr.contents.sa_data[2:6]))
                addresses.append(Address((item.ifa_name or b'').decode(errors='replace'), item.ifa_flags, address))
            entry = item.ifa_next
    finally:
        libc.freeifaddrs(head)
    return addresses


def announced(addresses: Iterable[Address]) -> list[str]:
    """The addresses another host can reach this one on: those of running interfaces other than loopback."""
    return [
        a.address
        for a in addresses
        if a.flags & (IFF_UP | IFF_RUNNING) == IFF_UP | IFF_RUNNING and not a.flags & IFF_LOOPBACK
    ]


def remote_peers(static_peers: str) -> list[str]:
    """The peers of a ROS_STATIC_PEERS value (';'-separated) that are not this host's loopback."""
    remote = []
    for peer in (p.strip() for p in static_peers.split(';')):
        if not peer or peer.lower() == 'localhost':
            continue
        try:
            if ipaddress.ip_address(peer).is_loopback:
                continue
        except ValueError:
            pass  # a host name: taken for another host
        remote.append(peer)
    return remote


def unreachable_warning(static_peers: str, addresses: Sequence[Address] | None) -> str | None:
    """Why peers on other hosts cannot reach a node starting now, or None if they can (or it is unknown)."""
    peers = remote_peers(static_peers)
    if not peers or addresses is None or announced(addresses):
        return None
    return (
        f'ROS_STATIC_PEERS names {", ".join(peers)}, but no network interface other than loopback is '
        'running with an IPv4 address: DDS reads the interfaces once, now, so this node announces '
        '127.0.0.1 only and those peers will never reach it; start it once the network is up'
    )
