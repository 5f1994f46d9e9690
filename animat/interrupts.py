"""Ctrl-C and SIGTERM: a command stops at a safe point, never halfway through writing a file.

While a :class:`Guard` is installed (``animat.cli.main`` installs one for the whole command,
:func:`guarded` for a block, :func:`deferred` for its block when none is), SIGINT raises
:class:`KeyboardInterrupt` and SIGTERM :class:`Terminated` (a ``KeyboardInterrupt``, so every
clean-up that handles a Ctrl-C handles a SIGTERM too), at once, except inside
:func:`deferred`: there a signal is only noted, and raised at the next :func:`check` or when
the outermost deferred block ends. Only the first signal is raised; later ones, while the
command winds up, are noted and dropped (:attr:`Guard.signum` keeps the first).

A signal that is ignored (``SIG_IGN``) when a guard is installed stays ignored: a background
job of a non-interactive shell ignores SIGINT, and SIGTERM still stops it. Python runs
signal handlers in the main thread only; in other threads these are no-ops.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

#: The signals a guard handles.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like a Ctrl-C (the CLI exits 143 for it, 130 for a Ctrl-C)."""


def exit_status(exc: BaseException) -> int:
    """The exit status of a command stopped by ``exc``: 128 + the signal's number."""
    return 128 + int(signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)


def exception(signum: int) -> KeyboardInterrupt:
    """The exception a guard raises for ``signum``."""
    return Terminated("SIGTERM") if signum == signal.SIGTERM else KeyboardInterrupt()


class Guard:
    """SIGINT and SIGTERM handlers that raise once, or note the signal while deferred.

    Attributes:
        signum: the first signal received (None: none yet).
        raised: its exception has been raised.
        depth: nesting depth of :func:`deferred` blocks (> 0: signals are only noted).
        previous: the handlers this guard replaced, by signal.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.raised = False
        self.depth = 0
        self.previous: dict[int, Any] = {}
        self.handler = self._handle  # one bound method: getsignal() returns this very object

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is None:
            self.signum = signum
        if self.depth == 0:
            self.check()

    def check(self) -> None:
        """Raise the noted signal's exception, unless it was raised already."""
        if self.signum is not None and not self.raised:
            self.raised = True
            raise exception(self.signum)

    def stop(self) -> None:
        """Raise the noted signal's exception, even when it was raised once before (a loop's
        safe point: a signal is a request to stop, also when its first raise was swallowed,
        e.g. in a ``__del__``)."""
        if self.signum is not None:
            self.raised = True
            raise exception(self.signum)

    def install(self) -> bool:
        """Install the handlers (main thread only; ignored signals stay ignored)."""
        if threading.current_thread() is not threading.main_thread():
            return False
        for s in SIGNALS:
            prev = signal.getsignal(s)
            if prev is signal.SIG_IGN or prev is None:
                continue
            signal.signal(s, self.handler)
            self.previous[s] = prev
        _stack.append(self)
        return True

    def active(self) -> bool:
        """Whether this guard's handlers are the ones installed now."""
        return any(signal.getsignal(s) is self.handler for s in self.previous)

    def uninstall(self, default: bool = False) -> None:
        """Put back the handlers it replaced (``default``: the system's default actions, for
        the last instants of a process: a signal then ends it as the signal does)."""
        if self in _stack:
            _stack.remove(self)
        for s, prev in self.previous.items():
            signal.signal(s, signal.SIG_DFL if default else prev)
        self.previous = {}


_stack: list[Guard] = []


def current() -> Guard | None:
    """The guard whose handlers are installed now (None: none, or not the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    while _stack and not _stack[-1].active():
        _stack.pop()  # replaced behind our back (or already removed): forget it
    return _stack[-1] if _stack else None


@contextlib.contextmanager
def guarded() -> Iterator[Guard]:
    """Install a fresh :class:`Guard` for the block (the previous handlers come back after)."""
    g = Guard()
    g.install()
    try:
        yield g
    finally:
        g.uninstall()


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold back SIGINT and SIGTERM until the block is done, then deliver them.

    Inside, :func:`check` raises a noted signal. Without an installed guard the block gets
    its own and, at its end, a noted signal goes to the handler that was there before
    (Python's Ctrl-C handler raises ``KeyboardInterrupt``; a default SIGTERM raises
    :class:`Terminated`).
    """
    g = current()
    own = None
    if g is None:
        own = Guard()
        if not own.install():
            yield
            return
        g = own
    previous = dict(g.previous)
    g.depth += 1
    try:
        yield
    finally:
        g.depth -= 1
        if own is not None:
            own.uninstall()
            if own.signum is not None and not own.raised:
                own.raised = True
                prev = previous.get(own.signum)
                if callable(prev):
                    prev(own.signum, None)
                else:
                    raise exception(own.signum)
        elif g.depth == 0:
            g.check()


def check() -> None:
    """A safe point: raise a signal noted by the installed guard (a loop calls it before
    each cycle; the signal stops it even when an earlier raise of it was swallowed)."""
    g = current()
    if g is not None:
        g.stop()
