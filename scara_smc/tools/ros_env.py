"""Loopback-only DDS discovery and a private ROS_DOMAIN_ID for every process we start.

DDS multicasts discovery on every interface by default. The tools and tests of this package
set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (unless the user chose otherwise) and take a
domain id no other run on this machine holds, recorded by an flock on a file in the temporary
directory, so that parallel runs never see each other's topics.
"""
from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO, MutableMapping

# Domain ids 1..100 (0 is the ROS default, left to interactive use; ids above 101 collide
# with ephemeral ports under Fast DDS's default port mapping).
DOMAIN_IDS = range(1, 101)
_held: list[IO] = []


def claim_domain_id(start: int | None = None) -> int:
    """Lock and return a ROS domain id that no other process of this machine holds.

    The lock lasts as long as this process. ``start`` is where the search begins (defaults to a
    value derived from the pid, so concurrent runs rarely contend).
    """
    ids = list(DOMAIN_IDS)
    first = (os.getpid() if start is None else start) % len(ids)
    for domain_id in ids[first:] + ids[:first]:
        lock = open(Path(tempfile.gettempdir()) / f'scara_smc_ros_domain_{domain_id}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _held.append(lock)
        return domain_id
    raise RuntimeError('every ROS domain id in 1..100 is held by another scara_smc run')


def without_domain_id(environ: MutableMapping[str, str] = os.environ) -> dict[str, str]:
    """A copy of ``environ`` without ROS_DOMAIN_ID, to start an ``experiment`` that claims a
    domain of its own: a node killed in one run stays matched to the readers and writers of
    its domain until its DDS lease runs out, and must not reach into the next run's graph."""
    return {k: v for k, v in environ.items() if k != 'ROS_DOMAIN_ID'}


def use_localhost_ros(environ: MutableMapping[str, str] = os.environ) -> MutableMapping[str, str]:
    """Make ``environ`` loopback-only with a private domain id, unless the user set them.

    ROS_LOCALHOST_ONLY (deprecated) and ROS_STATIC_PEERS are dropped when the range is set
    here, so that the range alone decides.
    """
    if 'ROS_AUTOMATIC_DISCOVERY_RANGE' not in environ:
        environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        environ.pop('ROS_LOCALHOST_ONLY', None)
        environ.pop('ROS_STATIC_PEERS', None)
    if 'ROS_DOMAIN_ID' not in environ:
        environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
    return environ
