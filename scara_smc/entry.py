"""The executables' entry points: SIGINT and SIGTERM handled from their first instruction.

A tool imports rclpy, numpy and matplotlib before its own ``main()`` can install signal
handlers; on a slow host that takes seconds, in which Ctrl-C used to print a
KeyboardInterrupt traceback. Every console script (``ros2 run scara_smc NAME`` runs the same
scripts) calls one of the functions below instead: it installs a handler first, then
imports the tool and calls its ``main()``. The nodes, ``experiment`` and ``recorder`` install
their own handling as their first step (they stop in order); until then, and in the tools
that have none (``report``, ``sweep``...), a signal ends the process with one line on
stderr and exit code 128 + the signal's number (130 for SIGINT, 143 for SIGTERM).

A signal is never lost on the way: Python drops an exception raised where it cannot
propagate (a weakref callback, ``__del__``: the import system's module locks are freed in
such a callback, dozens of times while a tool imports rclpy) and only prints "Exception
ignored"; the hook below delivers such a signal again, so that it ends the tool from the
next line of ordinary code. And every signal is remembered (``signal_received``): a tool
that takes over the handling (a node's runtime, ``experiment``, ``recorder``) looks at it
first, in case library code swallowed the exception.

Only what comes before the first line of this module is outside this: the interpreter's
own start (10-30 ms) and, in a colcon install, the generated script's lookup of its entry
point (about 0.1 s); Python's default handler applies there.

This module imports nothing but the standard library's ``importlib``, ``os``, ``signal``
and ``sys``, so that it is in place within a few milliseconds.
"""
import importlib
import os
import signal
import sys

from scara_smc import registry

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# Set (to anything): the entry point returns 0 at once, before the tool's imports, so that
# the time an executable takes to reach its handler can be measured (the console script
# that colcon generates looks itself up through importlib.metadata first, about 0.1 s).
PROBE_ENV = 'SCARA_SMC_ENTRY_PROBE'


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM while the tool has no handling of its own (a KeyboardInterrupt, so
    that the tools' ``except KeyboardInterrupt`` clauses still apply)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_received: list[int] = []  # every signal a handler took, in order
# s after a dropped signal's exception until its handler is called again, by SIGALRM (an
# alarm: never inside the hook itself, where a handler's exception would be dropped too)
_REDELIVERY_S = 0.002


def _interrupted(signum, frame):
    _received.append(signum)
    raise Interrupted(signum)


def signal_received() -> int | None:
    """The first SIGINT or SIGTERM this process took (None: none), for a tool that takes
    over the handling; a delivery still pending is cancelled (the caller handles it now)."""
    signal.setitimer(signal.ITIMER_REAL, 0)
    return _received[0] if _received else None


def _redeliver(alarm, frame):
    """SIGALRM: call the current handler of the dropped signal again."""
    signum = _received[0]
    handler = signal.getsignal(signum)
    if callable(handler):
        handler(signum, frame)


def _deliver_again(unraisable) -> None:
    """sys.unraisablehook: an exception that a signal handler raised (it carries the signal
    as ``signum``: Interrupted, experiment's own) and Python dropped (raised in a callback
    whose exceptions cannot propagate) is raised again: that signal's handler is called once
    more, by an alarm _REDELIVERY_S later, in whatever code runs then (dropped again, it
    comes back here). Anything else goes to the previous hook."""
    signum = getattr(unraisable.exc_value, 'signum', None)
    if signum not in _SIGNALS:
        return _previous_unraisablehook(unraisable)
    if not _received:  # raised by a handler of the tool's own
        _received.append(signum)
    signal.signal(signal.SIGALRM, _redeliver)
    signal.setitimer(signal.ITIMER_REAL, _REDELIVERY_S)
    return None


_previous_unraisablehook = sys.unraisablehook


def run(program: str, target: str) -> int:
    """Install the handler, import ``target`` ('module:function') and call it; its exit code,
    or 128 + the signal's number when a signal ended it (one line on stderr saying so)."""
    for signum in _SIGNALS:
        signal.signal(signum, _interrupted)
    sys.unraisablehook = _deliver_again
    if PROBE_ENV in os.environ:
        return 0
    started = False
    try:
        module_name, _, function = target.partition(':')
        main = getattr(importlib.import_module(module_name), function)
        started = True
        return main()
    except Exception as error:
        # rclpy's loader of its C extension (rpyutils) turns any exception raised while the
        # extension initialises, a signal's too, into an ImportError: its cause says which.
        # A C extension that swallows it and fails on its own (numpy's PyCapsule_Import of
        # datetime) leaves no cause: a signal taken before the failure is the failure's.
        interrupted = _interruption(error)
        if interrupted is None and _received:
            interrupted = Interrupted(_received[0])
        if interrupted is None:
            raise
    except Interrupted as signalled:
        interrupted = signalled
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)  # no delivery after the tool has ended
    print(f'{program}: interrupted ({interrupted})'
          + ('' if started else ' while starting; nothing was started'),
          file=sys.stderr, flush=True)
    return 128 + interrupted.signum


def _interruption(error: BaseException | None) -> Interrupted | None:
    """The Interrupted an exception was raised from (its __cause__ or __context__ chain): this
    module's, or a tool's own exception of a signal (it carries the signal as ``signum``)."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, Interrupted):
            return error
        signum = getattr(error, 'signum', None)
        if signum in _SIGNALS:
            return Interrupted(signum)
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


# The tool each executable runs, 'module:function' (one console script of setup.py each)
TARGETS = registry.package_targets()


def _entry_point(program: str):
    def main() -> int:
        return run(program, TARGETS[program])
    main.__name__ = main.__qualname__ = program
    main.__doc__ = f'The {program} executable: {TARGETS[program]}, signals handled from the start.'
    return main



# one module-level function per executable, named as it (setup.py's console_scripts)
globals().update({program: _entry_point(program) for program in TARGETS})
