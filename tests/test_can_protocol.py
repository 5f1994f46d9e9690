"""The CAN protocol: robot.dbc as the single source of truth, ids, strict decoding, README."""

import re
from pathlib import Path

import can
import cantools
import pytest

from contract import MODALITY_WIDTHS
from sim2real.protocol import (
    AUTONOMOUS_REASON_NAMES,
    AUTONOMOUS_REASON_TEXT,
    AUTONOMOUS_REASONS,
    DBC_PATH,
    DECIDE_AUTONOMOUS,
    DECIDE_BUSY,
    DECIDE_ERROR,
    DECIDE_NO_RULESET,
    DECIDE_OFF,
    DECIDE_OK,
    DECISION_TEXT,
    DECISIONS,
    ESTOP,
    FAULT,
    FAULT_BUS,
    FAULT_INTERNAL,
    FAULT_NAMES,
    FAULT_NONE,
    FAULT_ROBOT,
    FAULTS,
    INIT,
    MODALITIES,
    READY,
    REASON_NAMES,
    REASON_TEXT,
    REASONS,
    RUNNING,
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
        "DeployReady",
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


#: Per value table: the codes the protocol exports, by their names in the DBC.
CODE_TABLES = {
    ("Heartbeat", "State"): STATES,
    ("CycleStatus", "State"): STATES,
    ("Heartbeat", "FaultCode"): FAULTS,
    ("Decision", "Status"): DECISIONS,
    ("DeployResult", "Reason"): REASONS,
    ("AutonomousResult", "Reason"): AUTONOMOUS_REASONS,
}
STATE_CONSTANTS = {"init": INIT, "ready": READY, "running": RUNNING, "fault": FAULT, "estop": ESTOP}
#: Per value table: the named constants the protocol exports.
CODE_CONSTANTS = {
    ("Heartbeat", "State"): STATE_CONSTANTS,
    ("CycleStatus", "State"): STATE_CONSTANTS,
    ("Heartbeat", "FaultCode"): {
        "none": FAULT_NONE,
        "bus_error": FAULT_BUS,
        "robot_error": FAULT_ROBOT,
        "internal_error": FAULT_INTERNAL,
    },
    ("Decision", "Status"): {
        "ok": DECIDE_OK,
        "no_ruleset": DECIDE_NO_RULESET,
        "onboard_off": DECIDE_OFF,
        "error": DECIDE_ERROR,
        "busy": DECIDE_BUSY,
        "autonomous": DECIDE_AUTONOMOUS,
    },
}


def _dbc_signal(message, signal):
    """A signal of the DBC as cantools reads it (not through ``sim2real.protocol``)."""
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    return db.get_message_by_name(message).get_signal_by_name(signal)


@pytest.mark.parametrize("message,signal", list(CODE_CONSTANTS))
def test_exported_constants_are_the_dbcs_values_by_name(message, signal):
    sig = _dbc_signal(message, signal)
    for name, code in CODE_CONSTANTS[message, signal].items():
        assert code == sig.choice_to_number(name), f"{message}.{signal} {name!r}"


@pytest.mark.parametrize("message,signal", list(CODE_TABLES))
def test_code_tables_hold_every_value_of_the_dbc_by_name(message, signal):
    sig = _dbc_signal(message, signal)
    table = CODE_TABLES[message, signal]
    assert sorted(table) == sorted(str(v) for v in sig.choices.values())
    assert table == {name: sig.choice_to_number(name) for name in table}


@pytest.mark.parametrize(
    "names,message,signal",
    [
        (STATE_NAMES, "Heartbeat", "State"),
        (FAULT_NAMES, "Heartbeat", "FaultCode"),
        (REASON_NAMES, "DeployResult", "Reason"),
    ],
)
def test_code_names_are_the_dbcs_names_by_code(names, message, signal):
    sig = _dbc_signal(message, signal)
    assert names == {sig.choice_to_number(str(v)): str(v) for v in sig.choices.values()}


def test_every_code_has_a_text_for_people():
    assert REASON_NAMES[0] == "ok"
    assert set(REASONS) == set(REASON_TEXT)
    assert set(DECISIONS) == set(DECISION_TEXT)
    assert set(AUTONOMOUS_REASONS) == set(AUTONOMOUS_REASON_TEXT)
    assert AUTONOMOUS_REASON_NAMES[0] == "ok"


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
                  Onboard=0, Learning=0, HostAlive=1, Autonomous=0, GarbageCount=0,
                  Cycle=0)  # fmt: skip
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
