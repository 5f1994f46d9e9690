"""`animat view` (issue 5): the native viewer's checks, and the web viewer served on loopback
only, fetched over HTTP, stopped cleanly by SIGTERM or Ctrl-C."""

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import procs
import pytest
import rerun

from animat import viewer
from animat.cli import main
from animat.recording import Recorder
from animat.runner import run_episode

LINUX = sys.platform.startswith("linux")


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "episode.rrd"
    run_episode(
        "light-circle", cycles=30, controller="oracle", progress=False,
        hooks=[Recorder(path, name="light-circle")],
    )  # fmt: skip
    return path


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def descendants(pid):
    """Pids of every process below ``pid`` (from /proc)."""
    children = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def listening(pids):
    """(address, port) of every TCP socket in LISTEN state owned by ``pids`` (from /proc)."""
    inodes = set()
    for pid in pids:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
        except OSError:
            continue
    found = []
    for table, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        try:
            with open(table) as fh:
                lines = fh.read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if f[3] != "0A" or f[9] not in inodes:  # 0A: LISTEN
                continue
            hexaddr, hexport = f[1].split(":")
            raw = bytes.fromhex(hexaddr)
            if v6:
                words = [raw[i : i + 4][::-1] for i in range(0, 16, 4)]
                addr = socket.inet_ntop(socket.AF_INET6, b"".join(words))
            else:
                addr = socket.inet_ntop(socket.AF_INET, raw[::-1])
            found.append((addr, int(hexport, 16)))
    return found


@pytest.fixture
def web(rrd):
    """``start(*extra, ignore_sigint=False)`` serves ``rrd`` in an owned process group (the
    group is killed at the end); returns (proc, port, grpc, the printed line)."""
    started = []

    def start(*extra, ignore_sigint=False):
        port, grpc = free_port(), free_port()
        proc = procs.start(
            [sys.executable, "-m", "animat", "view", str(rrd), "--web", "--port", str(port),
             "--grpc-port", str(grpc), *extra],
            ignore_sigint=ignore_sigint, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        started.append(proc)
        line = proc.stdout.readline()  # blocks until the servers listen (or the command fails)
        if "serving" not in line:
            procs.kill_group(proc)
            pytest.fail(f"no address printed: {line!r} {proc.stderr.read()!r}")
        return proc, port, grpc, line

    try:
        yield start
    finally:
        for proc in started:
            procs.kill_group(proc)


@pytest.mark.skipif(not LINUX, reason="reads sockets from /proc")
@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT])
def test_web_viewer_serves_on_loopback_and_stops_cleanly(web, stop):
    proc, port, grpc, line = web()
    try:
        url = re.search(r"(http://\S+)", line).group(1)
        assert url.startswith(f"http://127.0.0.1:{port}/?url=")
        assert f"127.0.0.1%3A{grpc}%2Fproxy" in url
        with urllib.request.urlopen(url, timeout=30) as resp:
            assert resp.status == 200
            assert resp.headers.get_content_type() == "text/html"
            page = resp.read().decode("utf-8", "replace")
        assert "<html" in page.lower() and "rerun" in page.lower()
        assert "re_viewer.js" in page
        # The viewer's code comes from this server (the SDK's bundled viewer), not the web.
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/re_viewer.js", timeout=30) as js:
            assert js.status == 200 and len(js.read()) > 1000
        socks = listening([proc.pid, *descendants(proc.pid)])
        assert {port, grpc} <= {p for _, p in socks}
        assert all(addr == "127.0.0.1" for addr, _ in socks), socks
        kids = descendants(proc.pid)
        assert kids, "the rerun server runs as a child process"
    finally:
        proc.send_signal(stop)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "stopped" in out
    assert_stopped(kids, port, grpc)


def assert_stopped(kids, port, grpc, within=10.0):
    deadline = time.monotonic() + within  # the children exit with their parent: wait for it
    while time.monotonic() < deadline and [k for k in kids if _alive(k)]:
        time.sleep(0.05)
    assert not [k for k in kids if _alive(k)]
    for p in (port, grpc):
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", p)) != 0


@pytest.mark.skipif(not LINUX, reason="reads processes from /proc")
def test_web_viewer_started_with_sigint_ignored_stops_on_sigterm_within_2_s(web):
    """A background job of a non-interactive shell: SIGINT ignored, inherited by the rerun
    server too. SIGTERM still stops both, within 2 s."""
    proc, port, grpc, _ = web(ignore_sigint=True)
    kids = descendants(proc.pid)
    assert kids
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and "stopped" in out, err
    assert_stopped(kids, port, grpc, within=max(0.0, 2.0 - (time.monotonic() - t0)))
    assert time.monotonic() - t0 < 2.0


def _alive(pid):
    if not os.path.exists(f"/proc/{pid}"):
        return False
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_missing_recording(tmp_path, capsys):
    for extra in ([], ["--web"]):
        code, _, err = run_cli(capsys, "view", str(tmp_path / "nope.rrd"), *extra)
        assert code == 2 and "no recording" in err and len(err.strip().splitlines()) == 1


def test_not_a_recording(tmp_path, capsys):
    bad = tmp_path / "bad.rrd"
    bad.write_text("hello")
    code, _, err = run_cli(capsys, "view", str(bad), "--web")
    assert code == 2 and "not a rerun recording" in err and len(err.strip().splitlines()) == 1


@pytest.mark.skipif(not LINUX, reason="DISPLAY matters on Linux only")
def test_no_display_says_so_and_suggests_web(rrd, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, _, err = run_cli(capsys, "view", str(rrd))
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "no display" in err and f"animat view {rrd} --web" in err


def test_has_display():
    if LINUX:
        assert not viewer.has_display({})
        assert viewer.has_display({"DISPLAY": ":0"})
        assert viewer.has_display({"WAYLAND_DISPLAY": "wayland-0"})


def test_busy_port_and_bad_options(rrd, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        code, _, err = run_cli(capsys, "view", str(rrd), "--web", "--port", str(busy))
        assert code == 2 and "cannot listen on 127.0.0.1:" in err and "--port" in err
    code, _, err = run_cli(capsys, "view", str(rrd), "--web", "--bind", "localhost:80")
    assert code == 2 and "--bind takes an IP address" in err
    code, _, err = run_cli(capsys, "view", str(rrd), "--port", "9999")
    assert code == 2 and "--web" in err
    code, _, err = run_cli(capsys, "view", str(rrd), "--web", "--port", "70000")
    assert code == 2 and "1..65535" in err


def test_other_interfaces_only_when_asked(rrd, monkeypatch):
    seen = []
    monkeypatch.setattr(viewer, "_run", lambda cmd, ready: seen.append(cmd) or 0)
    monkeypatch.setattr(viewer, "_check_port", lambda *a: None)
    viewer.serve_web(str(rrd))
    viewer.serve_web(str(rrd), bind="0.0.0.0")
    default, exposed = seen
    assert default[default.index("--bind") + 1] == "127.0.0.1"
    assert exposed[exposed.index("--bind") + 1] == "0.0.0.0"
    assert default.count("--bind") == 1  # one address for the web server and its gRPC server
    assert "--serve-web" in default and "--web-viewer-port" in default


def test_the_viewer_is_the_sdks_own():
    binary = viewer.viewer_binary()
    assert os.path.dirname(binary).endswith("rerun_cli")
    assert viewer.check_version(binary) == rerun.__version__


def test_web_address():
    assert viewer.web_address("127.0.0.1", 9090, 9876) == (
        "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"
    )


def test_native_viewer_command(rrd, monkeypatch, capsys):
    seen = []

    def fake_run(cmd, ready):
        seen.append(cmd)
        assert ready(None)
        return 0

    monkeypatch.setattr(viewer, "_run", fake_run)
    monkeypatch.setenv("DISPLAY", ":99")
    assert main(["view", str(rrd)]) == 0
    (cmd,) = seen
    assert cmd[0] == viewer.viewer_binary() and cmd[1] == str(rrd)
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1"  # its gRPC server: loopback only
    assert "--serve-web" not in cmd
    assert "opening" in capsys.readouterr().out
