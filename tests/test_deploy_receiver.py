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
