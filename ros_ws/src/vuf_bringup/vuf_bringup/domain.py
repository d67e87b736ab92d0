"""Which ROS domain a graph run uses (DESIGN §3 Domains, issue 16).

`vuf run` joins the user's domain, as every ROS tool does: ``ROS_DOMAIN_ID`` from the
environment (0 when unset), or ``--domain N``. Then `ros2 topic echo` and `vuf param set` in
a second terminal with the same ROS_DOMAIN_ID see the running graph. ``--isolated`` takes a
free domain instead (tests, parallel runs): an exclusive lock file per domain id on this
machine, so two isolated runs never share a graph.
"""
from __future__ import annotations

import fcntl
import os
import random
from dataclasses import dataclass
from typing import IO, Mapping, Optional

# The largest id ROS accepts on Linux (ROS 2 docs, "The ROS_DOMAIN_ID": the DDS port formula
# runs out of ports above 232); 0..101 are safe everywhere, and isolated runs take those.
MAX_DOMAIN_ID = 232
ISOLATED_IDS = range(1, 101)


@dataclass
class Domain:
    """A domain id and how it was chosen ("environment", "--domain", "--isolated")."""

    id: int
    source: str
    lock: Optional[IO] = None  # held while the run lasts (isolated only)

    @property
    def isolated(self) -> bool:
        return self.source == "--isolated"

    def describe(self) -> str:
        how = {"environment": "the environment's ROS_DOMAIN_ID" if "ROS_DOMAIN_ID" in os.environ
               else "ROS_DOMAIN_ID unset: ROS's default",
               "--domain": "--domain", "--isolated": "--isolated: a free domain"}[self.source]
        return f"ROS_DOMAIN_ID {self.id} ({how})"

    def release(self) -> None:
        if self.lock is not None:
            self.lock.close()
            self.lock = None


def check_domain_id(value: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_DOMAIN_ID:
        raise ValueError(f"{what} {value!r} out of range: expected an integer in 0..{MAX_DOMAIN_ID}")
    return value


def environment_domain(env: Optional[Mapping[str, str]] = None) -> int:
    """The ROS_DOMAIN_ID of `env` (os.environ), 0 when unset or empty, as rcl reads it."""
    text = (os.environ if env is None else env).get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID={text!r} in the environment is not an integer") from None
    return check_domain_id(value, "ROS_DOMAIN_ID")


def lock_free_domain() -> Domain:
    """An exclusive lock on a free domain id in 1..100 (random order: parallel runs rarely race)."""
    ids = list(ISOLATED_IDS)
    random.shuffle(ids)
    for domain_id in ids:
        handle = open(f"/tmp/vuf-ros-domain-{domain_id}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return Domain(domain_id, "--isolated", handle)
        except OSError:
            handle.close()
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {ISOLATED_IDS.start}..{ISOLATED_IDS.stop - 1}")


def lock_graph(domain_id: int) -> "tuple[Optional[IO], str]":
    """(handle, "") holding the machine-wide lock "a vuf graph runs in this domain", or (None,
    the holder's pid) when another run holds it. Why a lock as well as looking at the graph:
    discovery is a best effort in time (a fresh participant saw a running graph only after
    more than 4 s on a loaded machine, and a second graph then joined the first); on one
    machine the lock answers at once and always. Graphs on other machines are found by
    discovery only (GraphRun._refuse_busy_domain)."""
    path = f"/tmp/vuf-graph-domain-{check_domain_id(domain_id, 'domain')}.lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        os.fchmod(fd, 0o666)  # another user's run must be able to take it after this one
    except OSError:
        pass  # not ours: its owner made it shareable
    handle = os.fdopen(fd, "r+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = handle.read().strip() or "unknown"
        handle.close()
        return None, holder
    handle.seek(0)
    handle.truncate()
    handle.write(str(os.getpid()))
    handle.flush()
    return handle, ""


def choose(domain: Optional[int] = None, isolated: bool = False) -> Domain:
    """The domain of one run: --domain N, --isolated, or the environment's."""
    if domain is not None and isolated:
        raise ValueError("--domain and --isolated exclude each other")
    if isolated:
        return lock_free_domain()
    if domain is not None:
        return Domain(check_domain_id(domain, "--domain"), "--domain")
    return Domain(environment_domain(), "environment")
