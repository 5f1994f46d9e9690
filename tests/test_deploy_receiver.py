"""DeployReceiver on its own (no node, no bus): one transfer gets exactly one verdict."""

from __future__ import annotations

import zlib

import can
import numpy as np

import controllers
from controllers import LCSConfig, ModuleSpec
from sim2real import pack_ruleset
from sim2real.onboard import OnboardRuntime
from sim2real.protocol import REASONS, Protocol
from sim2real.receiver import DeployReceiver, Verdict
from sim2real.transport import IsoTpLink

TIMEOUT_S = 2.0


def _blob() -> bytes:
    spec = ModuleSpec("lcs", (("light", 4),), "")
    cfg = LCSConfig(population_size=20)
    ctrl = controllers.build("monolithic", [spec], cfg, np.random.default_rng(1))
    return pack_ruleset(ctrl.to_dict())


def test_a_completed_transfer_polled_past_its_deadline_gets_one_verdict():
    """The last segment arrives, the next poll is past the deadline: judged once, as ok."""
    proto = Protocol(1)
    blob = _blob()
    crc = zlib.crc32(blob)
    to_host: list[can.Message] = []  # what the receiver sends (flow control, DeployResult)
    to_robot: list[can.Message] = []  # what the host link sends (the segments)
    verdicts: list[Verdict] = []
    runtime = OnboardRuntime()
    rx = DeployReceiver(proto, to_host.append, runtime, verdicts.append, timeout_s=TIMEOUT_S)
    host = IsoTpLink(proto, "host", to_robot.append)

    rx.begin(len(blob), crc, now=0.0)
    host.send(blob)
    for _ in range(10_000):
        host.process()
        while to_host:
            host.feed(to_host.pop(0))
        fed = bool(to_robot)
        while to_robot:
            rx.feed(to_robot.pop(0))
        if not host.transmitting and not to_robot:
            break  # every segment is fed; the receiver has not yet seen the last ones
        if not fed:
            rx.poll(now=0.0)  # within the deadline: flow control goes out
    assert not host.transmitting, "the host link sent the whole binary"
    assert rx.busy and not verdicts, "no verdict before the last segments are processed"

    rx.poll(now=TIMEOUT_S + 1.0)  # completes the transfer, and is past its deadline
    rx.poll(now=TIMEOUT_S + 2.0)

    assert [(v.accepted, v.reason) for v in verdicts] == [(True, "ok")]
    results = [m for m in to_host if m.arbitration_id == proto.frame_id("DeployResult")]
    assert len(results) == 1
    fields = proto.decode(results[0])[1]
    assert fields["Accepted"] == 1 and fields["Reason"] == REASONS["ok"]
    assert fields["Crc"] == crc
    assert not rx.busy and runtime.crc == crc


def _transfer(rx: DeployReceiver, host: IsoTpLink, to_host, to_robot, blob: bytes) -> None:
    """Run a whole transfer between the host link and the receiver (no bus)."""
    host.send(blob)
    for _ in range(10_000):
        host.process()
        while to_host:
            host.feed(to_host.pop(0))
        while to_robot:
            rx.feed(to_robot.pop(0))
        rx.poll(now=0.0)
        if rx.phase != "receiving":
            return
    raise AssertionError("the transfer did not complete")


def test_every_announcement_is_answered_and_one_transfer_at_a_time():
    """DeployReady for the one taken; busy (at once, with the newcomer's CRC) while it is
    received and while it is checked; a second ISO-TP first frame is not fed to it."""
    proto = Protocol(1)
    blob = _blob()
    crc = zlib.crc32(blob)
    to_host: list[can.Message] = []
    to_robot: list[can.Message] = []
    verdicts: list[Verdict] = []
    held: list = []  # the checks, run when the test says (the node's worker thread)
    runtime = OnboardRuntime()
    rx = DeployReceiver(
        proto,
        to_host.append,
        runtime,
        verdicts.append,
        timeout_s=TIMEOUT_S,
        submit=lambda job, done: held.append((job, done)),
    )
    host = IsoTpLink(proto, "host", to_robot.append)

    def sent(name: str) -> list[dict]:
        out = [proto.decode(m)[1] for m in to_host if m.arbitration_id == proto.frame_id(name)]
        to_host[:] = [m for m in to_host if m.arbitration_id != proto.frame_id(name)]
        return out

    rx.begin(len(blob), crc, now=0.0)
    assert sent("DeployReady") == [{"Size": len(blob), "Crc": crc}] and rx.phase == "receiving"
    rx.begin(100, 0xBEEF, now=0.0)
    assert [(v.reason, v.crc) for v in verdicts] == [("busy", 0xBEEF)]
    assert sent("DeployResult")[0]["Reason"] == REASONS["busy"]
    # another sender's first frame in the middle of the transfer is not the transfer's
    host.send(blob)
    host.process()
    first = to_robot.pop(0)
    assert rx.feed(first) and not rx.feed(first), "a second first frame is refused"
    to_robot.clear()
    host = IsoTpLink(proto, "host", to_robot.append)
    rx2 = DeployReceiver(
        proto, to_host.append, runtime, verdicts.append, timeout_s=TIMEOUT_S,
        submit=lambda job, done: held.append((job, done)),
    )  # fmt: skip
    rx2.begin(len(blob), crc, now=0.0)
    _transfer(rx2, host, to_host, to_robot, blob)
    assert rx2.phase == "checking" and len(held) == 1 and runtime.ruleset is None
    rx2.begin(100, 0xCAFE, now=0.0)
    assert verdicts[-1].reason == "busy" and verdicts[-1].crc == 0xCAFE
    job, done = held.pop()
    done(job(), None)  # the checks ran (elsewhere); their outcome comes back
    assert verdicts[-1] == Verdict(True, "ok", len(blob), crc)
    assert rx2.phase == "idle" and runtime.crc == crc


def test_an_unexpected_exception_while_checking_is_refused_as_internal_error():
    proto = Protocol(1)
    to_host: list[can.Message] = []
    verdicts: list[Verdict] = []
    errors: list = []
    held: list = []
    rx = DeployReceiver(
        proto, to_host.append, OnboardRuntime(), verdicts.append, timeout_s=TIMEOUT_S,
        submit=lambda job, done: held.append((job, done)), on_error=lambda *a: errors.append(a),
    )  # fmt: skip
    blob = _blob()
    rx.begin(len(blob), zlib.crc32(blob), now=0.0)
    to_robot: list[can.Message] = []
    _transfer(rx, IsoTpLink(proto, "host", to_robot.append), to_host, to_robot, blob)
    _job, done = held.pop()
    done(None, RecursionError("maximum recursion depth exceeded"))
    assert [(v.accepted, v.reason) for v in verdicts] == [(False, "internal_error")]
    assert errors and errors[0][0] == "deploy" and isinstance(errors[0][1], RecursionError)
    assert rx.phase == "idle"
