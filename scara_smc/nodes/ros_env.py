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
# The largest domain id Fast DDS (rmw_fastrtps_cpp) can open: its default port mapping
# (7400 + 250 x domain + 10 + 2 x participant) leaves the port range above it.
MAX_DOMAIN_ID = 232
_held: dict[int, IO] = {}  # domain id: its lock, held while this process runs
_held_namespaces: dict[int, IO] = {}  # domain id: the lock of this process's namespace in it


class DomainInUse(RuntimeError):
    """The ROS_DOMAIN_ID the user set is held by another scara_smc run on this machine."""


def _lock(domain_id: int, name: str = '', shared: bool = False) -> IO | None:
    """The lock of a domain (or of ``name`` within it, a graph's namespace), held by this
    process; None when another holds it."""
    suffix = name.strip('/').replace('/', '.')
    lock = open(Path(tempfile.gettempdir()) / (f'scara_smc_ros_domain_{domain_id}'
                                               + (f'_{suffix}' if suffix else '') + '.lock'),
                'w')
    try:
        fcntl.flock(lock, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
    except OSError:
        lock.close()
        return None
    return lock


def rcl_domain_id(text: str) -> int | None:
    """The domain id rcl takes from ROS_DOMAIN_ID = ``text``: ``strtoul(text, &end, 0)``, as
    rcl_get_default_domain_id reads it (leading white space and a '+' skipped, '0x' hex, a
    leading '0' octal, anything after the number ignored unless the number is 0), so that
    '221', ' 221', '+221', '0xDD' and '0335' are one domain and '00221' is 145. None for an
    empty or unset value (rcl's default); ValueError where rcl fails ('abc', ' ') and for a
    negative number (which strtoul wraps around to a domain no RMW accepts)."""
    if not text:
        return None
    rest = text.lstrip(' \t\n\v\f\r')
    sign = ''
    if rest[:1] in '+-' and rest:
        sign, rest = rest[0], rest[1:]
    if rest[:2].lower() == '0x' and rest[2:3] and rest[2:3] in '0123456789abcdefABCDEF':
        base, rest, digits = 16, rest[2:], '0123456789abcdefABCDEF'
    elif rest.startswith('0'):
        base, digits = 8, '01234567'
    else:
        base, digits = 10, '0123456789'
    length = next((i for i, c in enumerate(rest) if c not in digits), len(rest))
    if not length:  # nothing converted: strtoul's end is the whole text
        raise ValueError(f'ROS_DOMAIN_ID={text!r} is not an integral number (rcl refuses it)')
    number = int(rest[:length], base)
    if number == 0 and rest[length:]:
        raise ValueError(f'ROS_DOMAIN_ID={text!r} is not an integral number (rcl refuses it)')
    if sign == '-' and number:
        raise ValueError(f'ROS_DOMAIN_ID={text!r} is negative')
    if number > MAX_DOMAIN_ID:
        raise ValueError(f'ROS_DOMAIN_ID={text!r} is domain {number}: Fast DDS takes 0 to '
                         f'{MAX_DOMAIN_ID} (its ports, 7400 + 250 x domain + ..., end at '
                         '65535); choose another or unset it')
    return number


def lock_given_domain_id(environ: MutableMapping[str, str] = os.environ,
                         namespace: str = '') -> None:
    """Hold the lock of a ROS_DOMAIN_ID set by the user, as claim_domain_id does for its own:
    two experiments on one domain would drive each other's nodes. The domain is the one rcl
    will use (rcl_domain_id: '0xDD' is 221). Graphs in namespaces of their own ('/arm1')
    share the domain (each holds it shared and its namespace alone); a graph at the root
    holds it alone. DomainInUse if another run holds what this one needs; ValueError for a
    value rcl refuses."""
    value = environ.get('ROS_DOMAIN_ID', '')
    domain_id = rcl_domain_id(value)
    if domain_id is None or domain_id in _held:
        return
    spelled = '' if value == str(domain_id) else f' (domain {domain_id})'
    lock = _lock(domain_id, shared=bool(namespace))
    if lock is None:
        raise DomainInUse(f'ROS_DOMAIN_ID={value}{spelled} is in use by another scara_smc run '
                          'on this machine (an experiment or a test session) '
                          + ('at the root namespace' if namespace else '')
                          + ': two graphs in one namespace of one domain drive each other\'s '
                          'nodes; unset it to get a free one'
                          + ('' if namespace else ', or give each run a --namespace'))
    if namespace:
        own = _lock(domain_id, namespace)
        if own is None:
            lock.close()
            raise DomainInUse(f'ROS_DOMAIN_ID={value}{spelled}: namespace {namespace} is in '
                              'use by another scara_smc run on this machine; choose another '
                              '--namespace')
        _held_namespaces[domain_id] = own
    _held[domain_id] = lock


def claim_domain_id(start: int | None = None, shared: bool = False) -> int:
    """Lock and return a ROS domain id that no other process of this machine holds.

    The lock lasts as long as this process. ``start`` is where the search begins (defaults to a
    value derived from the pid, so concurrent runs rarely contend). ``shared``: then held
    shared, for runs in namespaces of their own to join (lock_given_domain_id).
    """
    ids = list(DOMAIN_IDS)
    first = (os.getpid() if start is None else start) % len(ids)
    for domain_id in ids[first:] + ids[:first]:
        lock = _lock(domain_id)
        if lock is None:
            continue
        if shared:
            fcntl.flock(lock, fcntl.LOCK_SH | fcntl.LOCK_NB)
        _held[domain_id] = lock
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


# Fast DDS's variables for an XML file of default profiles (2.x and 3.x)
_PROFILES_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
_FAST_DDS_RMWS = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
DISCOVERY_PROFILE = 'fastdds_discovery.xml'


def use_discovery_profile(environ: MutableMapping[str, str] = os.environ
                          ) -> MutableMapping[str, str]:
    """Point Fast DDS at the package's profile (config/fastdds_discovery.xml: 30 initial
    discovery announcements instead of 5) unless the user chose profiles already (either
    variable, or a DEFAULT_FASTRTPS_PROFILES.xml in the working directory) or another RMW.
    Must happen before the process's first participant; children inherit it."""
    from scara_smc.install import share_path
    if (any(name in environ for name in _PROFILES_VARIABLES)
            or environ.get('RMW_IMPLEMENTATION', _FAST_DDS_RMWS[0]) not in _FAST_DDS_RMWS
            or Path('DEFAULT_FASTRTPS_PROFILES.xml').exists()):
        return environ
    try:
        environ[_PROFILES_VARIABLES[0]] = str(share_path(DISCOVERY_PROFILE))
    except FileNotFoundError:  # an install without it: Fast DDS's defaults
        pass
    return environ


# --- Fast DDS shared memory left by killed processes -------------------------------------------
SHM_FOLDER = Path('/dev/shm')
# boost::interprocess writes the state of a managed segment in its first 32-bit word
_SEGMENT_INITIALISED = 2
# a segment is initialised within microseconds of its creation; one still not, after this
# long, belongs to a process killed while it was creating it
BROKEN_SEGMENT_AGE = 10.0  # s
_SEGMENT_SUFFIXES = ('_el', '_mutex', '_sl')


def remove_stale_shm_segments(folder: Path = SHM_FOLDER) -> list[str]:
    """Delete the Fast DDS shared-memory segments of participants that are gone.

    Two kinds: a segment a killed process left half-initialised (a participant that opens
    it, the port of a later participant on the same domain, waits for its initialisation
    forever, inside rclpy.init or node creation, where no signal reaches Python); and a
    segment whose owner died (SIGKILL leaves them all; they pile up in /dev/shm, hundreds of
    MB after a day of tests). A live participant holds an exclusive flock on each of its
    segments' ``_el`` files for its whole life, so a lock file nobody holds, older than
    BROKEN_SEGMENT_AGE, belongs to a dead one. Returns the names removed."""
    import fcntl
    import struct
    import time
    removed: list[str] = []
    try:
        entries = list(folder.glob('fastrtps_*'))
    except OSError:
        return removed
    now = time.time()
    for path in entries:
        if path.name.endswith(_SEGMENT_SUFFIXES):
            continue
        try:
            info = path.stat()
            with open(path, 'rb') as segment:
                head = segment.read(4)
        except OSError:
            continue
        if now - info.st_mtime <= BROKEN_SEGMENT_AGE:
            continue
        state = struct.unpack('<I', head)[0] if len(head) == 4 else None
        lock = path.with_name(path.name + '_el')
        if state == _SEGMENT_INITIALISED and lock.exists():
            try:
                with open(lock, 'rb') as handle:
                    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)  # released on close
            except BlockingIOError:
                continue  # its participant is alive
            except OSError:
                continue
        elif state == _SEGMENT_INITIALISED:
            continue  # no lock file to tell: leave it
        for name in (path.name, *(path.name + suffix for suffix in _SEGMENT_SUFFIXES)):
            try:
                (folder / name).unlink()
                removed.append(name)
            except OSError:  # gone already, or not ours to remove
                pass
    return removed
