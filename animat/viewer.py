"""``animat view``: open a recording in the rerun viewer shipped with the pinned SDK.

The viewer is the ``rerun`` binary inside the installed ``rerun-sdk`` wheel (the
``rerun_cli`` package), checked to be the SDK's own version, so a recording and the viewer
that shows it always match.

- native: ``rerun FILE --bind 127.0.0.1`` (the viewer's own gRPC server listens on loopback
  too); without a display (no ``DISPLAY`` or ``WAYLAND_DISPLAY`` on Linux) it says so in
  one line and suggests ``--web``;
- web: ``rerun FILE --serve-web --bind ADDR --web-viewer-port P --port G`` serves the web
  viewer over HTTP and the recording over gRPC. The rerun CLI listens on every interface
  (0.0.0.0) unless told otherwise; here both servers bind 127.0.0.1 unless ``--bind``
  names another address. It prints the address to open and stops cleanly on Ctrl-C or
  SIGTERM.

Stopping: a Ctrl-C or SIGTERM to ``animat view`` stops the viewer it started (SIGINT, as a
Ctrl-C would, then SIGTERM, then a kill). The viewer inherits the signals ``animat view``
ignores: when SIGINT is ignored (a background job of a non-interactive shell) it is stopped
by SIGTERM at once.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from urllib.parse import quote

from animat import interrupts

#: Default ports: the web viewer (HTTP) and its gRPC server (rerun's defaults).
WEB_PORT = 9090
GRPC_PORT = 9876
LOOPBACK = "127.0.0.1"


class ViewerError(ValueError):
    """The viewer cannot be started as asked; the message says what to do instead."""


def viewer_binary() -> str:
    """Path of the ``rerun`` binary shipped in the installed ``rerun-sdk``.

    Raises:
        ViewerError: when the SDK has no viewer binary.
    """
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise ViewerError("the rerun viewer is not installed; pip install rerun-sdk==0.41.*")
    name = "rerun.exe" if sys.platform.startswith("win") else "rerun"
    path = os.path.join(os.path.dirname(spec.origin), name)
    if not os.path.exists(path):
        raise ViewerError(f"the rerun viewer binary is missing at {path}; reinstall rerun-sdk")
    return path


def check_version(binary: str) -> str:
    """Check that ``binary`` is the SDK's own version; returns that version.

    Raises:
        ViewerError: when the versions differ (recordings and viewer must match).
    """
    import rerun

    res = subprocess.run(
        [binary, "--version"], capture_output=True, text=True, timeout=30, check=False
    )
    found = re.search(r"rerun-cli (\S+)", res.stdout + res.stderr)
    version = found.group(1) if found else "unknown"
    if version != rerun.__version__:
        raise ViewerError(
            f"the rerun viewer {binary} is version {version} but the SDK is "
            f"{rerun.__version__}; reinstall with pip install rerun-sdk=={rerun.__version__}"
        )
    return version


def check_recording(path: str) -> str:
    """Check that ``path`` is a readable ``.rrd`` file; returns its absolute path.

    Raises:
        FileNotFoundError: when there is no such file.
        ViewerError: when it is not a rerun recording.
    """
    if not os.path.isfile(path):
        raise FileNotFoundError(
            f"no recording {path} (`animat run PRESET` writes runs/PRESET-seedS/episode.rrd)"
        )
    from rerun.chunk import RrdReader

    try:
        RrdReader(path).recordings()
    except Exception as exc:  # the reader raises several kinds for a bad file
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ViewerError(f"{path} is not a rerun recording ({first})") from None
    return os.path.abspath(path)


def has_display(environ: dict[str, str] | None = None) -> bool:
    """Whether a native window can open (Linux/BSD: ``DISPLAY`` or ``WAYLAND_DISPLAY``)."""
    env = os.environ if environ is None else environ
    if sys.platform.startswith(("win", "darwin")):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def _check_port(bind: str, port: int, option: str) -> None:
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ViewerError(f"{option} takes a port number 1..65535, got {port!r}")
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((bind, port))
        except OSError as exc:
            raise ViewerError(
                f"cannot listen on {bind}:{port} ({exc.strerror or exc}); pick another with "
                f"{option}" + (" or another address with --bind" if bind != LOOPBACK else "")
            ) from None


def web_address(bind: str, port: int, grpc_port: int) -> str:
    """The address to open: the web viewer, pointed at the gRPC server of the recording."""
    host = socket.gethostname() if bind in ("0.0.0.0", "::") else bind
    if ":" in host:
        host = f"[{host}]"
    proxy = quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{port}/?url={proxy}"


def _wait_listening(bind: str, port: int, proc: subprocess.Popen, timeout: float) -> bool:
    host = LOOPBACK if bind in ("0.0.0.0", "") else ("::1" if bind == "::" else bind)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        with contextlib.suppress(OSError), socket.create_connection((host, port), timeout=0.5):
            return True
        time.sleep(0.1)
    return False


def _stop(proc: subprocess.Popen, grace: float = 5.0, sigint: bool = True) -> None:
    """Stop the viewer: SIGINT (what Ctrl-C sends; only when ``sigint``: the viewer does not
    ignore it), then SIGTERM, then kill, each after ``grace`` seconds."""
    if proc.poll() is not None:
        return
    sigint = sigint and not sys.platform.startswith("win")
    sigs = [signal.SIGINT, signal.SIGTERM] if sigint else [signal.SIGTERM]
    for sig in sigs:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(sig)
        try:
            proc.wait(timeout=grace)
            return
        except subprocess.TimeoutExpired:
            continue
    proc.kill()
    proc.wait()


def _last_line(log_path: str) -> str:
    try:
        with open(log_path, encoding="utf-8", errors="replace") as fh:
            lines = [ln.strip() for ln in fh if ln.strip()]
    except OSError:
        return ""
    for ln in reversed(lines):
        if "error" in ln.lower() or "panick" in ln.lower():
            return ln
    return lines[-1] if lines else ""


def _run(cmd: list[str], on_ready: Callable[[subprocess.Popen], bool]) -> int:
    """Run the viewer until it exits, Ctrl-C or SIGTERM; its log goes to a temporary file."""
    with tempfile.NamedTemporaryFile("w+", prefix="animat-view-", suffix=".log") as log:
        # Ctrl-C and SIGTERM raise here (a stop the user asked for: exit 0); the viewer
        # inherits an ignored SIGINT, so then only SIGTERM reaches it.
        sigint = signal.getsignal(signal.SIGINT) is not signal.SIG_IGN
        proc: subprocess.Popen | None = None
        with interrupts.guarded():
            try:
                with interrupts.deferred():  # started and known, or not started
                    proc = subprocess.Popen(
                        cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT
                    )
                if not on_ready(proc):
                    _stop(proc, sigint=sigint)
                    raise ViewerError(
                        f"the rerun viewer did not start: {_last_line(log.name) or 'no output'}"
                    )
                code = proc.wait()
            except KeyboardInterrupt:
                if proc is not None:
                    _stop(proc, sigint=sigint)
                print("animat: viewer stopped", flush=True)
                return 0
            finally:
                if proc is not None:
                    _stop(proc, sigint=sigint)
        if code != 0:
            raise ViewerError(f"the rerun viewer failed: {_last_line(log.name) or f'exit {code}'}")
    return 0


def view_native(path: str, port: int | None = None) -> int:
    """Open ``path`` in the native viewer (its gRPC server on loopback); returns 0.

    Raises:
        FileNotFoundError, ViewerError: a missing or bad file, no display, a failed start.
    """
    rrd = check_recording(path)
    if not has_display():
        raise ViewerError(
            f"no display to open the native viewer (DISPLAY/WAYLAND_DISPLAY unset); "
            f"serve it to a browser instead: animat view {path} --web"
        )
    binary = viewer_binary()
    version = check_version(binary)
    cmd = [binary, rrd, "--bind", LOOPBACK]
    if port is not None:
        _check_port(LOOPBACK, port, "--grpc-port")
        cmd += ["--port", str(port)]

    def ready(proc: subprocess.Popen) -> bool:
        print(f"animat: opening {path} in the rerun viewer {version}", flush=True)
        return True

    return _run(cmd, ready)


def serve_web(
    path: str,
    port: int = WEB_PORT,
    grpc_port: int = GRPC_PORT,
    bind: str = LOOPBACK,
    timeout: float = 60.0,
) -> int:
    """Serve ``path`` in the web viewer on ``bind`` until Ctrl-C or SIGTERM; returns 0.

    Args:
        path: the ``.rrd`` file.
        port: the web viewer's HTTP port.
        grpc_port: the port of the gRPC server that streams the recording to the page.
        bind: the address both servers listen on (default loopback only).
        timeout: seconds to wait for the servers to listen.

    Raises:
        FileNotFoundError, ViewerError: a missing or bad file, a busy port, a failed start.
    """
    rrd = check_recording(path)
    try:
        socket.getaddrinfo(bind, None, proto=socket.IPPROTO_TCP, flags=socket.AI_NUMERICHOST)
    except socket.gaierror:
        raise ViewerError(f"--bind takes an IP address (e.g. 127.0.0.1), got {bind!r}") from None
    if port == grpc_port:
        raise ViewerError(f"--port and --grpc-port must differ, both are {port}")
    _check_port(bind, port, "--port")
    _check_port(bind, grpc_port, "--grpc-port")
    binary = viewer_binary()
    version = check_version(binary)
    cmd = [
        binary,
        rrd,
        "--serve-web",
        "--bind",
        bind,
        "--web-viewer-port",
        str(port),
        "--port",
        str(grpc_port),
    ]

    def ready(proc: subprocess.Popen) -> bool:
        if not (
            _wait_listening(bind, port, proc, timeout)
            and _wait_listening(bind, grpc_port, proc, timeout)
        ):
            return False
        where = "loopback only" if bind in (LOOPBACK, "::1") else f"on {bind}"
        print(
            f"animat: serving {path} (rerun {version}, {where}) at "
            f"{web_address(bind, port, grpc_port)} ; Ctrl-C stops",
            flush=True,
        )
        return True

    return _run(cmd, ready)
