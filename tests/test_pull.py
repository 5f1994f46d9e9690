"""Reading a rule set back from the node (``PullBegin`` / ``PullReady`` / ``PullResult`` over
ISO-TP), ``animat hil --pull`` and the refinement loop (``animat.bench_refine``)."""

from __future__ import annotations

import functools
import hashlib
import json
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

import can
import numpy as np
import pytest

import controllers
import robot
from animat.cli import main
from animat.hil import run_hil
from animat.runner import run_episode
from controllers import LCSConfig, ModuleSpec
from sim2real import PullError, RobotNode, deploy, pack_ruleset, pull, unpack_ruleset
from sim2real.deploy import check_pulled
from sim2real.protocol import PULL_REASONS, Protocol
from sim2real.testing import no_open_buses, unique_channel  # noqa: F401 - autouse fixture
from sim2real.transport import IsoTpLink

ROOT = Path(__file__).resolve().parents[1]
FW = ROOT / "firmware"


def lcs_ruleset(seed: int, population: int = 300) -> dict:
    spec = ModuleSpec("lcs", (("light", 4),), "")
    cfg = LCSConfig(population_size=population)
    return controllers.build("monolithic", [spec], cfg, np.random.default_rng(seed)).to_dict()


RS = lcs_ruleset(1)


@pytest.fixture(scope="module")
def sim():
    with robot.make("light-circle", seed=0) as r:
        yield r


@pytest.fixture
def node_host(sim):
    """A lockstep node (no rule set yet) and the host's bus."""
    ch = unique_channel("pull")
    node_bus = can.Bus(interface="virtual", channel=ch)
    host = can.Bus(interface="virtual", channel=ch)
    node = RobotNode(node_bus, sim, mode="lockstep").start()
    try:
        yield node, host
    finally:
        node.stop()
        host.shutdown()
        node_bus.shutdown()


@functools.cache
def trained_light_circle() -> str:
    """A light-circle rule set trained for 300 cycles (JSON text)."""
    return json.dumps(run_episode("light-circle", cycles=300, seed=0, progress=False).ruleset)


@pytest.fixture
def trained(tmp_path) -> Path:
    path = tmp_path / "trained.json"
    path.write_text(trained_light_circle())
    return path


def strengths(rs: dict) -> list[float]:
    return [c["strength"] for m in rs["modules"].values() for c in m["classifiers"]]


# -- the protocol --------------------------------------------------------------------------------


def test_the_dbc_has_the_pull_frames():
    p = Protocol(1)
    assert p.frame_id("PullBegin") == 51 and p.length("PullBegin") == 0
    assert p.names("Robot") and {"PullReady", "PullResult"} <= set(p.names("Robot"))
    assert set(PULL_REASONS) >= {"ok", "no_ruleset", "busy", "transfer_timeout"}


def test_frozen_pull_is_the_deployed_rule_set(node_host):
    node, host = node_host
    crc = deploy(RS, host)
    got = pull(host)
    assert got.binary == pack_ruleset(RS), "frozen: the same bytes as deployed"
    assert got.crc == zlib.crc32(got.binary) == crc
    assert got.ruleset == unpack_ruleset(pack_ruleset(RS)) == node.active_ruleset
    assert node.stats["pulls_ok"] == 1
    assert pull(host).binary == got.binary, "a second pull: the same again"


def test_nothing_deployed_is_a_clear_error(node_host):
    node, host = node_host
    with pytest.raises(PullError, match="no rule set to send") as err:
        pull(host)
    assert err.value.reason == "no_ruleset" and node.stats["pulls_refused"] == 1


def test_no_node_is_no_answer():
    ch = unique_channel("pull-none")
    host = can.Bus(interface="virtual", channel=ch)
    try:
        with pytest.raises(PullError, match="did not answer") as err:
            pull(host, timeout_s=0.2)
        assert err.value.reason == "no_answer"
    finally:
        host.shutdown()


def _inject(monkeypatch, corrupt):
    """The host's ISO-TP link hands over ``corrupt(payload)`` instead of what came."""

    class Bad(IsoTpLink):
        def received(self):
            data = super().received()
            return corrupt(data) if data is not None else None

    monkeypatch.setattr(sys.modules["sim2real.deploy"], "IsoTpLink", Bad)


@pytest.mark.parametrize(
    "corrupt,reason",
    [
        (lambda b: b[:-7], "transfer_mismatch"),  # truncated
        (lambda b: b[:100] + bytes([b[100] ^ 0xFF]) + b[101:], "transfer_mismatch"),  # a bit
    ],
    ids=["truncated", "flipped"],
)
def test_a_bad_transfer_is_refused(node_host, monkeypatch, corrupt, reason):
    node, host = node_host
    deploy(RS, host)
    _inject(monkeypatch, corrupt)
    with pytest.raises(PullError, match="corrupted") as err:
        pull(host)
    assert err.value.reason == reason


def test_a_binary_failing_unpack_checks_is_refused():
    """Size and transfer CRC right but the binary's own checks fail (header CRC here)."""
    blob = bytearray(pack_ruleset(RS))
    blob[200] ^= 0xFF
    with pytest.raises(PullError, match="CRC-32 mismatch") as err:
        check_pulled(bytes(blob), len(blob), zlib.crc32(bytes(blob)))
    assert err.value.reason == "crc_mismatch"


def test_learning_pull_holds_the_node_runtimes_strengths(tmp_path, trained):
    out = tmp_path / "pulled.json"
    res = run_hil(
        "light-circle", cycles=200, seed=3, ruleset=str(trained), learning=True, pull=out,
        progress=False,
    )  # fmt: skip
    got = json.loads(out.read_text())
    deployed = unpack_ruleset(pack_ruleset(json.loads(trained.read_text())))
    assert strengths(got) != strengths(deployed), "learning on: the strengths moved"
    assert got["made_for"] == deployed["made_for"]
    assert res.metrics["hil"]["pulled_sha256"] == hashlib.sha256(out.read_bytes()).hexdigest()
    assert res.files["pulled"] == str(out)


def test_learning_pull_equals_the_node_runtime(node_host, trained):
    """On the virtual bus: the pulled strengths are those the node's runtime holds."""
    from sim2real import CanRobot, OnboardController

    node, host = node_host
    rs = json.loads(trained.read_text())
    deploy(rs, host)
    onboard = OnboardController(learning=True, seed=5, modules=list(rs["modules"]))
    body = CanRobot(host, 1)
    try:
        onboard.attach(body)
        obs = body.reset(5)
        for _ in range(60):
            d = onboard.decide(obs.messages)
            obs = body.step(d.motor)
            onboard.reward(1.0 if d.motor else -1.0)
        got = body.pull()
    finally:
        body.close()
    want = node._runtime.controller.to_dict()
    assert strengths(got.ruleset) == pytest.approx(strengths(want), abs=2**-17)
    assert strengths(got.ruleset) != strengths(unpack_ruleset(pack_ruleset(rs)))


# -- the CLI -------------------------------------------------------------------------------------


def test_cli_pull_writes_a_rule_set_that_loads_and_deploys(tmp_path, trained, capsys):
    out = tmp_path / "out.json"
    assert main(["hil", "light-circle", "--ruleset", str(trained), "--learning", "--cycles",
                 "100", "--pull", str(out), "--out", str(tmp_path / "h"), "-q"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert f"into {out}" in text
    m = json.loads((tmp_path / "h" / "metrics.json").read_text())
    assert m["hil"]["pulled_sha256"] == hashlib.sha256(out.read_bytes()).hexdigest()
    assert main(["run", "light-circle", "--ruleset", str(out), "--frozen", "--cycles", "20",
                 "--out", str(tmp_path / "r"), "-q", "--no-record"]) == 0  # fmt: skip
    again = tmp_path / "again.json"
    assert main(["hil", "light-circle", "--ruleset", str(out), "--cycles", "20", "--pull",
                 str(again), "--out", str(tmp_path / "h2"), "-q"]) == 0  # fmt: skip
    assert json.loads(again.read_text()) == json.loads(out.read_text()), "frozen: unchanged"


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--pull", "out.json"], "--pull reads a deployed rule set back"),
        (["--ruleset", "r.json", "--pull", "nowhere/out.json"], "no folder"),
    ],
)
def test_cli_pull_refusals(tmp_path, monkeypatch, capsys, args, msg):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.json").write_text(json.dumps(RS))
    code = main(["hil", "light-circle", "--cycles", "5", "-q", *args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and msg in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out.json").exists()


def test_cli_failed_pull_writes_nothing(tmp_path, trained, monkeypatch, capsys):
    _inject(monkeypatch, lambda b: b[:-1])
    out = tmp_path / "out.json"
    code = main(["hil", "light-circle", "--ruleset", str(trained), "--cycles", "5",
                 "--pull", str(out), "--out", str(tmp_path / "h"), "-q"])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and "corrupted" in err and len(err.splitlines()) == 1, err
    assert not out.exists() and not list(tmp_path.glob("out.json*"))


# -- the C engine --------------------------------------------------------------------------------


@functools.cache
def firmware_library() -> str:
    """'' when the host library is built (building it if need be), else why not."""
    from sim2real.firmware import load_library

    try:
        load_library()
        return ""
    except ValueError:
        pass
    if shutil.which("cc") is None or shutil.which("make") is None:
        return "no C compiler or make to build the firmware's host library"
    proc = subprocess.run(
        ["make", "-s", "-C", str(FW), "host", f"PYTHON={sys.executable}"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    if proc.returncode != 0:
        return f"make -C firmware host failed: {proc.stderr.strip()[-300:]}"
    return ""


def test_the_c_engine_and_the_python_engine_pull_the_same_json(tmp_path, trained):
    why = firmware_library()
    if why:
        pytest.skip(why)
    for engine in ("python", "firmware"):
        run_hil(
            "light-circle", cycles=150, seed=2, ruleset=str(trained), learning=True,
            pull=tmp_path / f"{engine}.json", progress=False, firmware=engine == "firmware",
        )  # fmt: skip
    py, fw = (tmp_path / "python.json").read_bytes(), (tmp_path / "firmware.json").read_bytes()
    assert py == fw
    assert strengths(json.loads(py)) != strengths(json.loads(trained.read_text()))


# -- the refinement loop -------------------------------------------------------------------------


def test_the_refinement_script_runs_and_writes_its_json(tmp_path, capsys):
    from animat import bench_refine

    out = tmp_path / "refine.json"
    assert bench_refine.main(["--seeds", "1", "--cycles", "50", "--train-cycles", "100",
                              "--eval-seeds", "1", "--eval-cycles", "30",
                              "--json", str(out)]) == 0  # fmt: skip
    r = json.loads(out.read_text())
    assert len(r["rows"]) == 1 and set(r["summary"]) >= {"deployed", "pulled", "difference"}
    assert "difference" in capsys.readouterr().out


def test_the_refinement_loop_refines_an_accuracy_rule_set(tmp_path, capsys):
    """--kind accuracy: an XCS rule set is trained, learns onboard and is pulled back."""
    from animat import bench_refine

    r = bench_refine.refine_loop(
        seeds=1, cycles=60, train_cycles=150, eval_seeds=1, eval_cycles=30, kind="accuracy",
        workdir=str(tmp_path),
    )  # fmt: skip
    assert r["kind"] == "accuracy" and len(r["rows"]) == 1
    assert r["rows"][0]["pulled_crc"] != 0
    with pytest.raises(ValueError, match="kind"):
        bench_refine.refine_loop(seeds=1, kind="xcs")
    with pytest.raises(SystemExit):
        bench_refine.main(["--kind", "xcs"])
    assert "invalid choice" in capsys.readouterr().err


def test_the_refinement_loop_sets_the_deployed_learners(capsys):
    """--learner-set KEY=VALUE goes into every deployed module whose config has the key;
    one no module has, a malformed one, or a value the config refuses is one line, exit 2."""
    from animat import bench_refine

    rs = {"modules": {"a": {"kind": "accuracy", "config": {"beta": 0.2, "mu": 0.04}},
                      "b": {"config": {"bid_tax": 0.01}}}}  # fmt: skip
    out = bench_refine.with_learner_settings(rs, bench_refine.parse_learner_sets(["beta=0.05"]))
    assert out["modules"]["a"]["config"] == {"beta": 0.05, "mu": 0.04}
    assert rs["modules"]["a"]["config"]["beta"] == 0.2  # a copy
    with pytest.raises(ValueError, match="'gamma'.*no module"):
        bench_refine.with_learner_settings(rs, {"gamma": 0.5})
    assert bench_refine.parse_learner_sets(["do_ga_subsumption=false"]) == {
        "do_ga_subsumption": False}  # fmt: skip
    with pytest.raises(SystemExit) as e:
        bench_refine.main(["--learner-set", "beta"])
    assert e.value.code == 2 and "KEY=VALUE" in capsys.readouterr().err
    args = ["--seeds", "1", "--cycles", "20", "--train-cycles", "50", "--eval-seeds", "1",
            "--eval-cycles", "20", "--learner-set"]  # fmt: skip
    assert bench_refine.main([*args, "bid_tax=0.02"]) == 0  # the strength LCS has it
    capsys.readouterr()
    assert bench_refine.main([*args, "beta=0.05"]) == 2  # ... not an XCS's beta
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'beta'" in err


def test_one_transfer_at_a_time_and_a_stalled_pull_times_out(node_host):
    """A host that never sends flow control: meanwhile a second pull and a deploy are refused
    ``busy``; the node ends the stalled pull with ``PullResult`` ``transfer_timeout``."""
    from sim2real.protocol import PULL_REASON_NAMES, REASON_NAMES

    node, host = node_host
    deploy(RS, host)
    p = Protocol(1)
    host.send(p.encode("PullBegin"))
    seen: dict[str, list[dict]] = {}

    def wait_for(name: str, timeout: float = 5.0) -> dict:
        import time

        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = host.recv(0.05)
            if msg is None or p.spec_name(msg.arbitration_id) is None:
                continue
            n = p.spec_name(msg.arbitration_id)
            if n in ("PullReady", "PullResult", "DeployResult", "DeployReady"):
                sig = p.decode(msg, sender="Robot")[1]
                seen.setdefault(n, []).append(sig)
                if n == name:
                    return sig
        raise AssertionError(f"no {name}: {seen}")

    ready = wait_for("PullReady")
    assert ready["Size"] == len(pack_ruleset(RS))
    host.send(p.encode("PullBegin"))
    assert PULL_REASON_NAMES[int(wait_for("PullResult")["Reason"])] == "busy"
    host.send(p.encode("DeployBegin", Size=100, Crc=7))
    busy = wait_for("DeployResult")
    assert REASON_NAMES[int(busy["Reason"])] == "busy" and int(busy["Crc"]) == 7
    end = wait_for("PullResult")
    assert PULL_REASON_NAMES[int(end["Reason"])] == "transfer_timeout"
    assert int(end["Crc"]) == int(ready["Crc"])
    assert pull(host).binary == pack_ruleset(RS), "the next pull goes through"
