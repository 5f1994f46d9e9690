"""The C99 firmware runtime (``firmware/``) against the Python onboard semantics.

The host build is compiled in the test run (``make -C firmware host``, the system C
compiler, ``-std=c99 -Wall -Wextra -Werror -Wconversion``) and loaded with ctypes; its
decisions must equal :func:`sim2real.firmware.onboard_controller`'s bit for bit, and its
parser must reject corrupted images exactly as :func:`sim2real.packing.unpack_ruleset`
does. The tests skip, saying why, where ``cc`` or ``make`` is missing.
"""

from __future__ import annotations

import csv
import ctypes
import functools
import os
import shutil
import signal
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from contract import MODALITY_WIDTHS
from controllers.onboard_random import OnboardRandom
from sim2real.firmware import LineError, load_library, onboard_controller, parse_line
from sim2real.packing import PackError, pack_ruleset, unpack_ruleset

ROOT = Path(__file__).resolve().parents[1]
FW = ROOT / "firmware"
MODALITIES = list(MODALITY_WIDTHS)

pytestmark = pytest.mark.skipif(
    shutil.which("cc") is None or shutil.which("make") is None,
    reason="the firmware tests compile C: install a C compiler and make "
    "(apt-get install build-essential)",
)


def _make(target: str) -> None:
    # PYTHON: the Python (with cantools) that generates the node's frame packing from the DBC
    proc = subprocess.run(
        ["make", "-s", "-C", str(FW), target, f"PYTHON={sys.executable}"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


@functools.cache
def library() -> ctypes.CDLL:
    """The host build's shared library (the host program is built with it)."""
    _make("host")
    return load_library(str(FW / "build" / "libanimat_fw.so"))


class Firmware:
    """One runtime of the host build, loaded with an image."""

    def __init__(self, blob: bytes):
        self.lib = library()
        self.rt = ctypes.create_string_buffer(self.lib.afw_runtime_size())
        self.image = ctypes.create_string_buffer(bytes(blob), len(blob))  # kept alive
        detail = ctypes.c_uint32(0)
        self.code = self.lib.afw_load(self.rt, self.image, len(blob), ctypes.byref(detail))
        self.detail = detail.value

    @property
    def reason(self) -> str:
        return self.lib.afw_reason_name(self.code).decode()

    def seed(self, seed: int) -> None:
        self.lib.afw_seed(self.rt, seed)

    def decide(self, messages: dict[str, int]) -> int:
        values = (ctypes.c_uint32 * 10)()
        present = 0
        for name, v in messages.items():
            k = MODALITIES.index(name)
            values[k] = v
            present |= 1 << k
        motor = ctypes.c_uint8(0)
        rc = self.lib.afw_decide(self.rt, values, present, ctypes.byref(motor))
        assert rc == 0, rc
        return motor.value


# ---- rule sets of every architecture and both kinds ---------------------------------------

ACC = ["lcs.kind=accuracy", "coordinator.kind=accuracy"]
SYSTEMS = {
    "monolithic-strength": ("light-circle", []),
    "monolithic-accuracy": ("light-circle", ["lcs.kind=accuracy"]),
    "hierarchical-strength": ("heat-light", []),
    "hierarchical-accuracy": ("heat-light", ACC),
    "vectorial-strength": ("two-lights-vectorial", []),
    "vectorial-accuracy": ("two-lights-vectorial", ["lcs.kind=accuracy"]),
    "switch-strength": ("three-switch", []),
    "switch-accuracy": ("three-switch", ACC),
    "switch-mixed": ("three-switch", ["coordinator.kind=accuracy"]),
}


@functools.cache
def trained(system: str) -> bytes:
    """A short-trained rule set's binary."""
    from animat.runner import run_episode

    preset, sets = SYSTEMS[system]
    res = run_episode(preset, cycles=600, seed=3, overrides=sets, progress=False)
    return pack_ruleset(res.ruleset)


def python_motors(blob: bytes, seed: int, stream: list[dict[str, int]]) -> list[int]:
    ctrl = onboard_controller(unpack_ruleset(blob), seed)
    return [ctrl.decide(m).motor for m in stream]


def c_motors(blob: bytes, seed: int, stream: list[dict[str, int]]) -> list[int]:
    fw = Firmware(blob)
    assert fw.code == 0, (fw.reason, fw.detail)
    fw.seed(seed)
    return [fw.decide(m) for m in stream]


def random_stream(rng: np.random.Generator, n: int, sparse: float = 0.3) -> list[dict[str, int]]:
    """Messages of every modality; each one zero with probability ``sparse`` (so modules go
    inactive, and switches and coordinators see every activity pattern)."""
    out = []
    for _ in range(n):
        m = {}
        for name, bits in MODALITY_WIDTHS.items():
            m[name] = 0 if rng.random() < sparse else int(rng.integers(1 << bits))
        out.append(m)
    return out


@pytest.mark.parametrize("system", list(SYSTEMS))
def test_every_architecture_decides_as_python_bit_for_bit(system):
    blob = trained(system)
    stream = random_stream(np.random.default_rng(7), 3000)
    for seed in (0, 12345):
        assert c_motors(blob, seed, stream) == python_motors(blob, seed, stream)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    system=st.sampled_from(list(SYSTEMS)),
    seed=st.integers(0, 2**64 - 1),
    stream=st.lists(
        st.fixed_dictionaries(
            {name: st.integers(0, (1 << bits) - 1) for name, bits in MODALITY_WIDTHS.items()}
        ),
        min_size=1,
        max_size=200,
    ),
)
def test_hypothesis_streams_agree(system, seed, stream):
    blob = trained(system)
    assert c_motors(blob, seed, stream) == python_motors(blob, seed, stream)


@pytest.mark.parametrize("system", ["hierarchical-strength", "switch-accuracy"])
def test_recorded_episodes_agree(system, tmp_path):
    """The messages an episode actually produced (its episode.csv's msg_ columns)."""
    from animat.runner import run_episode

    blob = trained(system)
    preset, sets = SYSTEMS[system]
    run_episode(preset, cycles=1500, seed=11, overrides=sets, out_dir=str(tmp_path),
                progress=False)  # fmt: skip
    with open(tmp_path / "episode.csv") as f:
        rows = list(csv.DictReader(f))
    stream = [
        {k[4:]: int(v, 2) for k, v in r.items() if k.startswith("msg_") and k[4:] in MODALITIES}
        for r in rows
    ]
    assert len(stream) == 1500 and all(stream)
    assert c_motors(blob, 5, stream) == python_motors(blob, 5, stream)


def test_the_onboard_semantics_differ_from_the_simulators_in_the_draws_and_on_boundaries():
    """Same rule set, same messages: with numpy's generator the simulator's controller and
    the onboard one decide differently (another stream of bid noise); with the same
    generator the two direction rules disagree only for vectors on a boundary between two
    directions to within rounding (equal weights of neighbouring proposals: an untrained
    rule's strength is exactly its initial one)."""
    import math

    from controllers.architectures import from_dict, nearest_direction, nearest_direction_exact

    blob = trained("hierarchical-strength")
    rs = unpack_ruleset(blob)
    stream = random_stream(np.random.default_rng(2), 2000)
    onboard = python_motors(blob, 9, stream)
    numpy_draws = from_dict(rs, np.random.default_rng(9))
    numpy_draws.learning = False
    assert [numpy_draws.decide(m).motor for m in stream] != onboard
    apart = []

    def both(vx, vy, stay_below):
        exact = nearest_direction_exact(vx, vy, stay_below)
        if exact != nearest_direction(vx, vy, stay_below):
            apart.append((vx, vy))
        return exact

    watched = from_dict(rs, OnboardRandom(9))
    watched.learning = False
    watched.direction = both
    assert [watched.decide(m).motor for m in stream] == onboard
    for vx, vy in apart:  # 22.5 degrees (mod 45) from north, to within rounding
        off = math.degrees(math.atan2(vx, vy)) % 45.0
        assert abs(off - 22.5) < 1e-9, (vx, vy, off)


# ---- the host program and animat decide print the same lines ------------------------------


def _lines(stream: list[dict[str, int]], rewards: bool = False) -> str:
    out = []
    for k, m in enumerate(stream):
        toks = [f"{n}={v:0{MODALITY_WIDTHS[n]}b}" for n, v in m.items()]
        if k % 2:  # any order
            toks.reverse()
        if rewards and k % 3 == 0:
            toks.append("r=1" if k % 2 else "r=-0.5")
        out.append(" ".join(toks))
    return "\n".join(out) + "\n"


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run(cmd: list[str], text: str, timeout: float = 120, env=None) -> subprocess.CompletedProcess:
    """Run ``cmd`` on ``text``; this test owns the process: its own session (process group)
    with SIGINT at its default, killed as a group when anything goes wrong."""
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_default_sigint)  # fmt: skip
    try:
        out, err = proc.communicate(text, timeout=timeout)
        return subprocess.CompletedProcess(cmd, proc.returncode, out, err)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("system", ["vectorial-accuracy", "switch-mixed"])
def test_host_program_and_animat_decide_print_the_same_lines(system, tmp_path):
    library()  # builds the host program too
    blob = trained(system)
    path = tmp_path / "rules.bin"
    path.write_bytes(blob)
    text = _lines(random_stream(np.random.default_rng(4), 400), rewards=True)
    host = _run([str(FW / "build" / "animat_fw_host"), "--seed", "77", str(path)], text)
    ref = _run([sys.executable, "-m", "animat", "decide", "--seed", "77", str(path)], text)
    assert host.returncode == 0 and ref.returncode == 0, (host.stderr, ref.stderr)
    assert host.stdout == ref.stdout and len(host.stdout.splitlines()) == 400


def test_host_program_refuses_mistakes_with_one_line(tmp_path):
    library()
    blob = trained("monolithic-strength")
    good = tmp_path / "rules.bin"
    good.write_bytes(blob)
    bad = tmp_path / "bad.bin"
    bad.write_bytes(blob[:-5])
    host = str(FW / "build" / "animat_fw_host")
    cases = [
        ([host, str(bad)], "light=1100\n", 3, "truncated"),
        ([host, str(good)], "light=11\n", 2, "line 1"),
        ([host, str(good)], "light=1100\nlight=0001 r=x\n", 2, "line 2"),
        ([host, str(good)], "heat=0001\n", 2, "line 1"),  # light, which it reads, is missing
    ]
    for cmd, text, code, words in cases:
        proc = _run(cmd, text)
        assert proc.returncode == code, (cmd, proc.stderr)
        assert words in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        ref = _run([sys.executable, "-m", "animat", "decide", *cmd[1:]], text)
        assert ref.returncode == code, (cmd, ref.stderr)  # animat decide says the same


def test_parse_line_names_the_problem():
    assert parse_line("light=1100 r=-0.5", 1) == ({"light": 12}, -0.5)
    assert parse_line("food=0001 light=1000 r=light:1,food:2", 1, ["light", "food"]) == (
        {"food": 1, "light": 8},
        {"light": 1.0, "food": 2.0},
    )
    for line, words in [("", "empty"), ("lite=1100", "unknown modality"),
                        ("light=1100 light=0001", "twice"), ("light=112", "binary digits"),
                        ("r=1 light=1100", "last"), ("light=1100 r=nan", "finite"),
                        ("light=1100 r=x:1", "MODULE:PAYOFF")]:  # fmt: skip
        with pytest.raises(LineError, match=words):
            parse_line(line, 3, ["light"])


# ---- corrupted images: rejected by C exactly as by Python ---------------------------------


def _python_reason(blob: bytes) -> str:
    try:
        unpack_ruleset(blob)
    except PackError as exc:
        return exc.reason
    return "ok"


def _with_crc(b: bytearray) -> bytes:
    struct.pack_into("<I", b, 12, 0)
    struct.pack_into("<I", b, 12, zlib.crc32(bytes(b)))
    return bytes(b)


def corrupt(blob: bytes, rng: np.random.Generator) -> bytes:
    """A corrupted image: bytes flipped, cut or extended, as a transfer might; half of the
    time the CRC is fixed up again (a corruption the CRC does not catch), within the
    header, descriptors and tables (the parts both parsers read field by field)."""
    b = bytearray(blob)
    (n_mod,) = struct.unpack_from("<H", blob, 32)
    tables_end = 40 + 40 * n_mod
    for k in range(n_mod):
        off, size = struct.unpack_from("<II", blob, 40 + 40 * k + 32)
        tables_end = max(tables_end, off + size)
    kind = int(rng.integers(5))
    if kind == 0:  # flipped bits anywhere
        for pos in rng.integers(0, len(b), size=int(rng.integers(1, 6))):
            b[int(pos)] ^= 1 << int(rng.integers(8))
    elif kind == 1:  # cut short
        b = b[: int(rng.integers(0, len(b)))]
    elif kind == 2:  # extended
        b += bytes(rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8))
    else:  # a field of the header, a descriptor or a record changed, CRC fixed
        pos = int(rng.integers(4, tables_end - 1)) if kind == 3 else int(rng.integers(4, 48))
        if 12 <= pos < 16:
            pos = 16
        width = [1, 2, 4][int(rng.integers(3))]
        pos = min(pos, tables_end - width)
        value = [0, 1, 0xFF, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF, int(rng.integers(1 << 32))]
        v = value[int(rng.integers(len(value)))] & ((1 << (8 * width)) - 1)
        b[pos : pos + width] = v.to_bytes(width, "little")
        return _with_crc(b)
    return bytes(b)


def _fuzz(n: int) -> dict[str, int]:
    rng = np.random.default_rng(2026)
    blobs = [trained(s) for s in ("monolithic-strength", "hierarchical-accuracy",
                                     "switch-mixed", "vectorial-strength")]  # fmt: skip
    seen: dict[str, int] = {}
    for i in range(n):
        bad = corrupt(blobs[i % len(blobs)], rng)
        py = _python_reason(bad)
        fw = Firmware(bad)
        assert fw.reason == py, (i, py, fw.reason, fw.detail)
        seen[py] = seen.get(py, 0) + 1
    return seen


def test_corrupted_images_are_rejected_as_python_rejects_them():
    seen = _fuzz(1500)
    assert {"truncated", "crc_mismatch", "bad_size", "bad_layout"} <= set(seen), seen


@pytest.mark.slow
def test_ten_thousand_corrupted_images():
    seen = _fuzz(10_000)
    assert len(seen) >= 5, seen


@functools.cache
def sanitised_host() -> str:
    _make("sanitize")
    return str(FW / "build" / "asan" / "animat_fw_host")


def test_sanitised_build_decides_as_python(tmp_path):
    """The host program built with -fsanitize=address,undefined: the same lines as the
    Python reference, and no report from the sanitisers (any makes it exit non-zero)."""
    host = sanitised_host()
    env = {**os.environ, "ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}  # fmt: skip
    for system in ("hierarchical-accuracy", "switch-strength", "vectorial-strength"):
        path = tmp_path / f"{system}.bin"
        path.write_bytes(trained(system))
        stream = random_stream(np.random.default_rng(8), 500)
        proc = _run([host, "--seed", "1", str(path)], _lines(stream), env=env)
        assert proc.returncode == 0, proc.stderr
        want = python_motors(trained(system), 1, stream)
        assert proc.stdout.split() == [f"{m:04b}" for m in want]


def test_older_images_are_refused_by_version():
    blob = trained("monolithic-strength")
    b = bytearray(blob)
    struct.pack_into("<H", b, 4, 2)
    fw = Firmware(_with_crc(b))
    assert fw.reason == "unsupported_version" and fw.detail == 2


@pytest.mark.slow
def test_a_million_lockstep_decisions():
    total = 0
    for k, system in enumerate(SYSTEMS):
        blob = trained(system)
        stream = random_stream(np.random.default_rng(100 + k), 112_000)
        assert c_motors(blob, k, stream) == python_motors(blob, k, stream)
        total += len(stream)
    assert total >= 1_000_000


ARM = shutil.which("arm-none-eabi-gcc")


@pytest.mark.firmware
@pytest.mark.skipif(
    ARM is None,
    reason="the Cortex-M4 build needs arm-none-eabi-gcc: apt-get install gcc-arm-none-eabi "
    "libnewlib-arm-none-eabi",
)
def test_cortex_m4_build_fits_three_switch_in_16_kib_ram_and_64_kib_flash(tmp_path):
    """The runtime compiles for a Cortex-M4 with -Werror -Wconversion; a firmware of it
    with three-switch's rule set (the image in flash, the runtime sized to its largest
    module) fits the issue's 16 KiB of RAM and 64 KiB of flash."""
    import json

    _make("cortex-m4")
    blob = trained("switch-strength")
    path = tmp_path / "rules.bin"
    path.write_bytes(blob)
    largest = max(len(m["classifiers"]) for m in unpack_ruleset(blob)["modules"].values())
    proc = subprocess.run(
        ["make", "-s", "-C", str(FW), "cortex-m4-size", f"IMAGE={path}",
         f"DEFS=-DAFW_MAX_CLASSIFIERS={largest}"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    sizes = json.loads(proc.stdout.strip().splitlines()[-1])
    flash, ram = sizes["text"] + sizes["data"], sizes["data"] + sizes["bss"]
    assert flash > len(blob) and flash <= 64 * 1024, sizes
    assert sizes["runtime"] > 0 and ram <= 16 * 1024, sizes


def test_the_c_unit_tests_pass_under_the_sanitisers():
    """``make -C firmware test``: the runtime's own C tests (generator, CRC-32, masks, the
    JSON checker), built with AddressSanitizer and UBSan."""
    _make("test")


# ---- firmware in the loop -----------------------------------------------------------------


@pytest.mark.parametrize("system", ["hierarchical-strength", "switch-mixed"])
def test_hil_firmware_writes_the_python_nodes_episode_byte_for_byte(system, tmp_path):
    """`animat hil PRESET --ruleset R --firmware`: the compiled runtime decides on the node's
    side of the virtual bus; episode.csv is the Python node's, byte for byte."""
    from animat.hil import run_hil

    library()
    preset, _sets = SYSTEMS[system]
    rules = tmp_path / "rules.bin"
    rules.write_bytes(trained(system))
    runs = {}
    for engine in ("python", "firmware"):
        out = tmp_path / engine
        res = run_hil(preset, cycles=300, seed=4, ruleset=str(rules), out_dir=str(out),
                      progress=False, firmware=engine == "firmware")  # fmt: skip
        assert res.metrics["hil"]["engine"] == engine
        assert res.metrics["timing"]["bus"]["node"]["decisions"] == 300
        runs[engine] = (out / "episode.csv").read_bytes()
    assert runs["firmware"] == runs["python"]
    motors = {line.split(b",")[3] for line in runs["firmware"].splitlines()[1:]}
    assert len(motors) > 1, "the episode saw more than one move"


def test_hil_firmware_mistakes_are_one_line(tmp_path, capsys, monkeypatch):
    from animat.cli import main

    rules = tmp_path / "rules.bin"
    rules.write_bytes(trained("monolithic-strength"))
    base = ["hil", "light-circle", "--cycles", "5", "--out", str(tmp_path / "o"), "-q"]
    cases = [
        (["--firmware"], "give --ruleset"),
    ]
    monkeypatch.setenv("ANIMAT_FIRMWARE_LIB", str(tmp_path / "missing.so"))
    cases.append((["--ruleset", str(rules), "--firmware"], "make -C firmware host"))
    for extra, words in cases:
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err


QEMU = shutil.which("qemu-system-arm")


@pytest.mark.firmware
@pytest.mark.skipif(
    ARM is None or QEMU is None,
    reason="the lockstep check under QEMU needs arm-none-eabi-gcc and qemu-system-arm: "
    "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm",
)
def test_lockstep_under_qemu_on_a_cortex_m4(tmp_path):
    """The host program built for a Cortex-M4 (software double from libgcc) and run on QEMU's
    mps2-an386 board, files, stdin and stdout by semihosting: the Python reference's lines,
    12,000 decisions over four architectures and both kinds."""
    _make("qemu")
    elf = str(FW / "build" / "m4" / "animat_fw_host.elf")
    total = 0
    for k, system in enumerate(["hierarchical-strength", "vectorial-accuracy",
                                "switch-mixed", "monolithic-accuracy"]):  # fmt: skip
        blob = trained(system)
        path = tmp_path / f"{system}.bin"
        path.write_bytes(blob)
        stream = random_stream(np.random.default_rng(40 + k), 3000)
        cmd = [QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
               "-semihosting-config",
               f"enable=on,target=native,arg=animat_fw_host,arg=--seed,arg={k},arg={path}",
               "-kernel", elf]  # fmt: skip
        proc = _run(cmd, _lines(stream), timeout=300)
        assert proc.returncode == 0, proc.stderr
        want = [f"{m:04b}" for m in python_motors(blob, k, stream)]
        assert proc.stdout.split() == want, system
        total += len(want)
    assert total >= 10_000


# ---- the node loop skeleton: frames packed by cantools' generated C ------------------------


class _Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("len", ctypes.c_uint8), ("data", ctypes.c_uint8 * 8)]


@functools.cache
def node_library() -> ctypes.CDLL:
    _make("node")  # generates build/gen/robot.{c,h} from sim2real/robot.dbc, then compiles
    lib = load_library(str(FW / "build" / "libanimat_fw_node.so"))  # the runtime's bindings
    lib.afw_node_size.restype = ctypes.c_size_t
    lib.afw_node_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint8, ctypes.c_int]
    lib.afw_node_sense.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32),
                                   ctypes.c_uint32]  # fmt: skip
    lib.afw_node_sensor_frame.argtypes = [ctypes.c_void_p, ctypes.c_uint32,
                                          ctypes.POINTER(_Frame)]  # fmt: skip
    lib.afw_node_receive.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Frame),
                                     ctypes.POINTER(_Frame)]  # fmt: skip
    return lib


def node_with(lib: ctypes.CDLL, blob: bytes, node_id: int = 3):
    """The node skeleton over a runtime that loaded ``blob``: ``(node, keep)``, ``keep``
    holding the buffers the node points into (alive as long as the node is used)."""
    rt = ctypes.create_string_buffer(lib.afw_runtime_size())
    image = ctypes.create_string_buffer(blob, len(blob))
    assert lib.afw_load(rt, image, len(blob), ctypes.byref(ctypes.c_uint32())) == 0
    node = ctypes.create_string_buffer(lib.afw_node_size())
    lib.afw_node_init(node, rt, node_id, 1)
    return node, (rt, image)


def _frame(msg) -> _Frame:
    f = _Frame(msg.arbitration_id, len(msg.data))
    for k, b in enumerate(msg.data):
        f.data[k] = b
    return f


def test_node_skeleton_speaks_the_dbc_and_decides_as_python():
    """The C node skeleton, its frames packed by the C that cantools generates from
    robot.dbc: OnboardControl and Decide from the Python protocol go in, its Decision
    frames decode with the Python protocol to the Python reference's motors, and its
    SensorMsgs frame is the Python node's, byte for byte (node id 3)."""
    import can

    from sim2real.protocol import MODALITIES, Protocol

    lib = node_library()
    proto = Protocol(3)
    blob = trained("switch-mixed")
    node, _keep = node_with(lib, blob)
    reply = _Frame()

    def ask(seq):
        rc = lib.afw_node_receive(node, _frame(proto.encode("Decide", Seq=seq)), reply)
        assert rc == 1
        msg = can.Message(arbitration_id=reply.id, data=bytes(reply.data[: reply.len]),
                          is_extended_id=False)  # fmt: skip
        name, sig = proto.decode(msg, sender="Robot")
        assert name == "Decision" and sig["Seq"] == seq
        return sig["Status"], sig["Motor"]

    assert ask(1)[0] == 2  # onboard_off until OnboardControl
    control = proto.encode("OnboardControl", Enable=1, Learning=0, Seed=77)
    assert lib.afw_node_receive(node, _frame(control), reply) == 0
    stream = random_stream(np.random.default_rng(12), 400)
    want = python_motors(blob, 77, stream)
    for k, m in enumerate(stream):
        values = (ctypes.c_uint32 * 10)(*[m[n] for n in MODALITIES_ORDER])
        lib.afw_node_sense(node, values, 0x3FF)
        assert ask(k & 0xFF) == (0, want[k]), k
        out = _Frame()
        assert lib.afw_node_sensor_frame(node, k, ctypes.byref(out)) == 0
        sig = {s: m[n] for n, s, _bits in MODALITIES}
        py = proto.encode("SensorMsgs", **sig, Present=0x3FF, Cycle8=k & 0xFF)
        assert (out.id, bytes(out.data[: out.len])) == (py.arbitration_id, bytes(py.data))
    learn = proto.encode("OnboardControl", Enable=1, Learning=1, Seed=77)
    lib.afw_node_receive(node, _frame(learn), reply)
    assert ask(9)[0] == 0  # it learns: both kinds learn onboard (a strength switch, XCS modules)


MODALITIES_ORDER = list(MODALITY_WIDTHS)
