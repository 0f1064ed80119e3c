"""Helpers for tests that start processes: their tree, their listening
sockets (read from /proc, no extra package), and signals sent once a child
is busy."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def process_tree(pid: int) -> list[int]:
    """pid and all its descendants, from /proc/<pid>/stat parent links."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(entry.name)] = int(fields[1])
    tree, frontier = [pid], [pid]
    while frontier:
        frontier = [child for child, parent in parents.items() if parent in frontier]
        tree += frontier
    return tree


def _hex_address(text: str, v6: bool) -> str:
    raw = bytes.fromhex(text)
    if not v6:
        return ".".join(str(b) for b in raw[::-1])
    words = [raw[i : i + 4][::-1].hex() for i in range(0, 16, 4)]
    return ":".join("".join(words)[i : i + 4] for i in range(0, 32, 4))


def listening_sockets(pid: int) -> list[tuple[str, int, int]]:
    """(address, port, owner pid) of every TCP socket listening in the
    process tree of pid (IPv4 addresses dotted, IPv6 as 8 hex groups)."""
    inodes = {}
    for p in process_tree(pid):
        try:
            for fd in Path(f"/proc/{p}/fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes[target[8:-1]] = p
        except OSError:
            continue
    found = []
    for table, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        for line in Path(table).read_text().splitlines()[1:]:
            parts = line.split()
            local, state, inode = parts[1], parts[3], parts[9]
            if state == "0A" and inode in inodes:  # TCP_LISTEN
                address, port = local.split(":")
                found.append((_hex_address(address, v6), int(port, 16), inodes[inode]))
    return found


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def signal_when_busy(proc, signum=signal.SIGINT, cpu=4.0, timeout=120.0):
    """Send signum once the child has used `cpu` seconds of CPU (well into
    its run, whatever the machine's load).

    Raises:
        AssertionError: The child is still running but has not used that much
            CPU within ``timeout`` [s] of wall time: its work is elsewhere (a
            pool's workers: watch them instead), and the signal would land
            at an arbitrary point of it after a long wait.
    """
    deadline = time.monotonic() + timeout
    while proc.poll() is None and cpu_seconds(proc.pid) < cpu:
        if time.monotonic() > deadline:
            proc.kill()
            proc.communicate()
            raise AssertionError(f"the child used under {cpu} s of CPU in {timeout} s of wall time")
        time.sleep(0.05)
    proc.send_signal(signum)


def alive(pid: int) -> bool:
    """True while pid exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_gone(pid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not alive(pid):
            return True
        time.sleep(0.05)
    return not alive(pid)
