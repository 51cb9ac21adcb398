"""Where a process's sockets are bound, read from /proc alone (Linux; no tool needed): the
tests that check that nothing of ours receives beyond loopback (DDS, Ray)."""
from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import NamedTuple

LOOPBACK = frozenset({"127.0.0.1", "::1", "::ffff:127.0.0.1"})
_TCP_LISTEN = "0A"


class BoundSocket(NamedTuple):
    kind: str      # "tcp", "tcp6", "udp" or "udp6"
    address: str   # the bound local address, e.g. "0.0.0.0", "::", "127.0.0.1"
    port: int


def bound_sockets(kinds: tuple[str, ...] = ("tcp", "tcp6", "udp", "udp6")
                  ) -> dict[int, BoundSocket]:
    """{socket inode: BoundSocket} of this machine's UDP sockets and listening TCP sockets of
    `kinds`."""
    sockets = {}
    for kind in kinds:
        width = 16 if kind.endswith("6") else 4
        for line in Path(f"/proc/net/{kind}").read_text().splitlines()[1:]:
            fields = line.split()
            if kind.startswith("tcp") and fields[3] != _TCP_LISTEN:
                continue
            address, port = fields[1].split(":")
            raw = bytes.fromhex(address)
            # The kernel prints the address as 32-bit words in host (little-endian) order.
            packed = b"".join(raw[i:i + 4][::-1] for i in range(0, width, 4))
            family = socket.AF_INET if width == 4 else socket.AF_INET6
            sockets[int(fields[9])] = BoundSocket(kind, socket.inet_ntop(family, packed),
                                                  int(port, 16))
    return sockets


def socket_inodes(pid: int) -> set[int]:
    """Inodes of the sockets process `pid` holds open (empty once it has ended)."""
    inodes = set()
    try:
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:  # closed meanwhile
                continue
            if target.startswith("socket:["):
                inodes.add(int(target[len("socket:["):-1]))
    except OSError:  # the process ended, or is not ours
        pass
    return inodes


def descendants(pid: int) -> set[int]:
    """Every living process below `pid` in the process tree."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # the process ended
            continue
        ppid = int(text.rsplit(")", 1)[1].split()[1])
        children.setdefault(ppid, []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found
