"""The CAN protocol: robot.dbc as the single source of truth, ids, strict decoding, README."""

import re
from pathlib import Path

import can
import cantools
import pytest

from contract import MODALITY_WIDTHS
from sim2real.protocol import (
    DBC_PATH,
    DECISION_TEXT,
    DECISIONS,
    FAULT_NAMES,
    MODALITIES,
    REASON_NAMES,
    REASON_TEXT,
    REASONS,
    STATE_NAMES,
    STATES,
    InvalidFrame,
    Protocol,
    load_dbc,
    protocol_table,
    value_codes,
)
from sim2real.testing import no_open_buses  # noqa: F401 - autouse fixture

README = Path(__file__).resolve().parents[1] / "README.md"


def test_dbc_loads_strictly_and_is_written_for_node_1():
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    assert db.messages
    for m in db.messages:
        assert m.frame_id >> 5 == 1, f"{m.name} is not written for node 1"
        assert not m.is_extended_frame
        assert m.senders in (["Host"], ["Robot"])
        assert m.comment, f"{m.name} needs a comment for the README table"
    names = {m.name for m in db.messages}
    for needed in (
        "Heartbeat",
        "HostHeartbeat",
        "Estop",
        "ClearFaults",
        "MotorCmd",
        "SensorMsgs",
        "RawUs",
        "RawIr",
        "Reward",
        "DeployBegin",
        "DeployResult",
        "IsoTpToRobot",
        "IsoTpToHost",
    ):
        assert needed in names
    # CANSimple's layout: command ids are unique within a node's 32-id block
    cmds = [m.frame_id & 0x1F for m in db.messages]
    assert len(set(cmds)) == len(cmds)


@pytest.mark.parametrize("node_id", [0, 1, 7, 62])
def test_ids_are_node_id_shifted_like_cansimple(node_id):
    p = Protocol(node_id)
    for m in load_dbc().messages:
        assert p.frame_id(m.name) == (node_id << 5) | (m.frame_id & 0x1F)
    msg = p.encode("MotorCmd", Motor=5, Seq=9, Speed=0)
    assert msg.arbitration_id == (node_id << 5) | 5
    assert p.decode(msg) == ("MotorCmd", {"Motor": 5, "Seq": 9, "Speed": 0})
    with pytest.raises(InvalidFrame, match="node"):
        Protocol(node_id + 1 if node_id < 62 else 0).decode(msg)


@pytest.mark.parametrize("bad", [-1, 63, 64])
def test_node_id_range(bad):
    with pytest.raises(ValueError, match="0..62"):
        Protocol(bad)
    with pytest.raises(TypeError):
        Protocol("1")


def test_modalities_are_the_contracts_and_match_the_sensor_frame():
    assert {name: bits for name, _signal, bits in MODALITIES} == MODALITY_WIDTHS
    assert [name for name, _s, _b in MODALITIES] == list(MODALITY_WIDTHS)
    msg = load_dbc().get_message_by_name("SensorMsgs")
    sigs = {s.name: s for s in msg.signals}
    for _name, signal, bits in MODALITIES:
        assert sigs[signal].length == bits
    assert sigs["Present"].length == len(MODALITIES)
    # Present's bit order is the one the DBC's comment documents for peers
    documented = re.search(r"\(([^)]*)\)", msg.comment).group(1).split(", ")
    assert documented == [signal for _name, signal, _bits in MODALITIES]


def test_codes_are_the_dbcs_value_tables():
    db = load_dbc()

    def table(message, signal):
        sig = db.get_message_by_name(message).get_signal_by_name(signal)
        return {str(v): int(k) for k, v in sig.choices.items()}

    assert STATES == table("Heartbeat", "State") == table("CycleStatus", "State")
    assert STATE_NAMES == {code: name for name, code in STATES.items()}
    assert FAULT_NAMES == {v: k for k, v in table("Heartbeat", "FaultCode").items()}
    assert DECISIONS == table("Decision", "Status")
    assert REASONS == table("DeployResult", "Reason")
    assert REASON_NAMES[REASONS["crc_mismatch"]] == "crc_mismatch"


def test_every_code_has_a_text_for_people():
    assert REASON_NAMES[0] == "ok"
    assert set(REASONS) == set(REASON_TEXT)
    assert set(DECISIONS) == set(DECISION_TEXT)


def test_a_code_the_dbc_lacks_fails_loudly():
    with pytest.raises(LookupError, match=r"Heartbeat.State lacks the value\(s\) warp"):
        value_codes("Heartbeat", "State", ("ready", "warp"))
    with pytest.raises(LookupError, match="no value table"):
        value_codes("MotorCmd", "Seq", ("ok",))
    with pytest.raises(LookupError, match="no signal"):
        value_codes("Heartbeat", "Nope")


def _m(arb, data=b"", **kw):
    return can.Message(arbitration_id=arb, data=data, is_extended_id=kw.pop("ext", False), **kw)


@pytest.mark.parametrize(
    "msg,why",
    [
        (_m(0x25, b"\x05\x00\x00"), "bytes"),
        (_m(0x25, b"\x05\x00\xe8\x07"), "outside"),
        (_m(0x25, bytes(4), ext=True), "extended"),
        (_m(0x25, is_remote_frame=True, dlc=4), "remote"),
        (_m(0x3A, bytes(8)), "unknown command"),
        (_m(0x45, bytes(4)), "node 2"),
        (_m(0x25, bytes(4), is_fd=True), "FD"),
        (can.Message(is_error_frame=True), "error frame"),
    ],
)
def test_strict_decoding_names_the_problem(msg, why):
    with pytest.raises(InvalidFrame, match=why):
        Protocol(1).decode(msg)


def test_sender_filter():
    p = Protocol(1)
    hb = p.encode("Heartbeat", State=1, FaultCode=0, Counter=3, Lockstep=0, RulesetLoaded=0,
                  Onboard=0, Learning=0, HostAlive=1, GarbageCount=0, Cycle=0)  # fmt: skip
    assert p.decode(hb, sender="Robot")[0] == "Heartbeat"
    with pytest.raises(InvalidFrame, match="sent by the robot"):
        p.decode(hb, sender="Host")


def test_encode_is_strict():
    p = Protocol(1)
    with pytest.raises(ValueError, match="Speed"):
        p.encode("MotorCmd", Motor=1, Seq=0, Speed=5000)
    with pytest.raises(ValueError, match="no message"):
        p.encode("Nope")


def test_readme_protocol_table_is_generated_from_the_dbc():
    text = README.read_text(encoding="utf-8")
    m = re.search(r"<!-- protocol-table:begin -->\n(.*?)\n<!-- protocol-table:end -->", text, re.S)
    assert m, "README.md needs the protocol table between protocol-table markers"
    assert m.group(1).strip() == protocol_table().strip(), (
        "README's protocol table is stale: paste the output of sim2real.protocol_table()"
    )
