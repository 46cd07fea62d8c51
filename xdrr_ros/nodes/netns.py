# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Two "hosts" on one machine for DDS tests and benchmarks: two Linux network namespaces joined by a veth
pair (root only; ``ip`` from iproute2).

``with HostPair("t1") as hosts:`` makes namespaces ``xdrr-t1-a`` / ``xdrr-t1-b``, each with its loopback up
and one end of the veth, addressed ``10.213.<subnet>.1/30`` (a) and ``.2/30`` (b) — a private range no real
network here uses; leaving the block deletes both (which deletes the veth). :meth:`HostPair.popen` runs a
command inside a namespace with the given environment (``ip netns exec`` keeps it). The namespaces share the
file system, /dev/shm included: Fast DDS still does not use shared memory across them, because its host id is
a hash of the host name and the IPv4 addresses, which differ per namespace (see docs/security.md).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

SUBNET_PREFIX = "10.213"


def unavailable_reason() -> str | None:
    """Why namespaces cannot be made here (not root, no ``ip``, ``ip netns`` refused), or None."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "iproute2's ip is not installed"
    probe = f"xdrr-probe-{os.getpid()}"
    made = _ip("netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"ip netns add failed: {made.stderr.strip()}"
    _ip("netns", "del", probe, check=False)
    return None


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=10)


class HostPair:
    """Namespaces ``a`` and ``b`` joined by a veth pair (see the module doc); ``subnet`` picks 10.213.<subnet>.0/30."""

    def __init__(self, tag: str, subnet: int = 7):
        self.names = {h: f"xdrr-{tag}-{h}" for h in "ab"}
        self.links = {h: f"xv{tag}{h}"[:15] for h in "ab"}
        self.addresses = {"a": f"{SUBNET_PREFIX}.{subnet}.1", "b": f"{SUBNET_PREFIX}.{subnet}.2"}

    def __enter__(self):
        self.close()  # a namespace of the same name left by a killed run
        try:
            for h in "ab":
                _ip("netns", "add", self.names[h])
            _ip("link", "add", self.links["a"], "type", "veth", "peer", "name", self.links["b"])
            for h in "ab":
                ns, link = self.names[h], self.links[h]
                _ip("link", "set", link, "netns", ns)
                _ip("-n", ns, "addr", "add", f"{self.addresses[h]}/30", "dev", link)
                _ip("-n", ns, "link", "set", "lo", "up")
                _ip("-n", ns, "link", "set", link, "up")
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Delete both namespaces (and so the veth); quiet when they do not exist."""
        for name in self.names.values():
            _ip("netns", "del", name, check=False)
        _ip("link", "del", self.links["a"], check=False)

    def popen(self, host: str, argv, env, **kwargs) -> subprocess.Popen:
        """Start ``argv`` in namespace ``host`` ('a' or 'b') with environment ``env``."""
        return subprocess.Popen(["ip", "netns", "exec", self.names[host], *argv], env=env, **kwargs)

    def received_bytes(self, host: str) -> int:
        """Bytes received so far on ``host``'s end of the veth."""
        out = _ip("-n", self.names[host], "-j", "-s", "link", "show", "dev", self.links[host]).stdout
        return int(json.loads(out)[0]["stats64"]["rx"]["bytes"])
