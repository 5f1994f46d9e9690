"""Rule-set export: json -> bin -> json round trip, fixed-point precision, C header, CLI;
strength and accuracy (XCS) modules alike."""

from __future__ import annotations

import base64
import json
import math
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import controllers
from animat.cli import main
from controllers import LCSConfig, ModuleSpec, Rule, from_dict, ruleset_from_dict
from controllers.xcs_config import XCSConfig
from sim2real import STRENGTH_STEP, PackError, load_ruleset, pack_ruleset, ruleset_to_c
from sim2real import unpack_ruleset as unpack
from sim2real.packing import (
    DESCRIPTOR_SIZE,
    FORMAT_VERSION,
    HEADER_SIZE,
    binary_crc,
    check_header,
    header_crc,
    strength_to_fixed,
)

HALF_STEP = STRENGTH_STEP / 2
#: The accuracy kind's stated precisions (half a step of each fixed-point field).
PRECISION = {"prediction": 2.0**-17, "error": 2.0**-17, "fitness": 2.0**-32, "as_size": 2.0**-13}
#: What an accuracy classifier's numbers become in the binary: the grid of each field.
GRID = {
    "prediction": lambda x: round(x * 2**16) / 2**16,
    "error": lambda x: round(x * 2**16) / 2**16,
    "fitness": lambda x: max(round(x * 2**31), int(x > 0)) / 2**31,
    "as_size": lambda x: round(x * 2**12) / 2**12,
}
DATA = Path(__file__).resolve().parent / "data" / "rulesets_v1"


def lcs_ruleset(seed=0, population=300, **cfg):
    """A fresh monolithic light rule set, as ``ruleset_to_dict`` writes it."""
    cfg.setdefault("ga_replace", min(10, population))
    config = LCSConfig(population_size=population, **cfg)
    spec = ModuleSpec("lcs", (("light", 4),), "")
    return controllers.build("monolithic", [spec], config, np.random.default_rng(seed)).to_dict()


def xcs_ruleset(seed=0, population=300, steps=3000, architecture="monolithic"):
    """A light rule set of accuracy modules that has learned a little: random 4-bit
    messages, +1 for one move per message and -2 for the others (the robot's payoffs)."""
    cfg = XCSConfig(population_size=population, payoff_range=3.0, p_explr=0.3)
    specs = [ModuleSpec("lcs", (("light", 4),), "")]
    if architecture == "hierarchical":
        specs = [ModuleSpec("light", (("light", 4),), "light"),
                 ModuleSpec("heat", (("heat", 4),), "heat")]  # fmt: skip
    ctrl = controllers.build(architecture, specs, cfg, np.random.default_rng(seed), coordinator=cfg)
    rng = np.random.default_rng(seed + 100)
    for _ in range(steps):
        msgs = {"light": int(rng.integers(16)), "heat": int(rng.integers(16))}
        motor = ctrl.decide(msgs).motor
        ctrl.reward(1.0 if motor == (5 * msgs["light"]) % 16 else -2.0)
    return ctrl.to_dict()


def quantised(rs):
    """What a binary gives back of ``rs``: every module with its kind, without its state,
    strengths on the fixed-point grid and clamped into the module's bounds, an accuracy
    classifier's numbers on their grids."""
    modules = {}
    for name, mod in rs["modules"].items():
        if mod.get("kind") == "accuracy":
            classifiers = [{k: GRID[k](v) if k in GRID else v for k, v in c.items()}
                           for c in mod["classifiers"]]  # fmt: skip
            modules[name] = {"kind": "accuracy", "config": mod["config"],
                             "classifiers": classifiers}  # fmt: skip
            continue
        lo, hi = mod["config"]["min_strength"], mod["config"]["max_strength"]

        def grid(s, lo=lo, hi=hi):
            return min(max(strength_to_fixed(s) * STRENGTH_STEP, lo), hi)

        classifiers = [{"rule": c["rule"], "strength": grid(c["strength"])}
                       for c in mod["classifiers"]]  # fmt: skip
        modules[name] = {"kind": mod.get("kind", "strength"), "config": mod["config"],
                         "classifiers": classifiers}  # fmt: skip
    return {**rs, "modules": modules}


#: Accuracy numbers at the edges of their fields (they fit).
EDGES = {
    "prediction": [-32768.0, 32767.99998, -2.0, 1000.0, 2.0**-18, -(2.0**-17)],
    "error": [0.0, 65535.99998, 2.0**-17],
    "fitness": [1.0, 5e-324, 1e-12, 2.0**-32, 2.0**-31, 0.5 + 2.0**-33],
    "as_size": [1.0, 1048575.9998, 1.0 + 2.0**-13],
}


@st.composite
def accuracy_module(draw):
    """An accuracy module by the contract: unique rules, numerosities within N."""
    cb, ab = draw(st.integers(1, 12)), draw(st.integers(1, 5))
    n_actions = draw(st.integers(0, 2**ab))
    size = draw(st.integers(n_actions or 2**ab, 40))  # covering needs room for every action
    cfg = XCSConfig(condition_bits=cb, action_bits=ab, population_size=size, n_actions=n_actions,
                    payoff_range=draw(st.sampled_from([3.0, 1000.0])))  # fmt: skip
    keys = draw(st.lists(st.tuples(st.text("01*", min_size=cb, max_size=cb),
                                   st.integers(0, cfg.actions_used - 1)),
                         unique=True, max_size=min(size, 12)))  # fmt: skip

    def number(field, lo, hi):
        return draw(st.one_of(st.floats(lo, hi), st.sampled_from(EDGES[field])))

    classifiers, left = [], size - len(keys)
    for cond, action in keys:
        extra = draw(st.integers(0, left))
        left -= extra
        classifiers.append({
            "rule": f"{cond} -> {action:0{ab}b}",
            "prediction": number("prediction", -32768.0, 32767.99),
            "error": number("error", 0.0, 65535.99),
            "fitness": number("fitness", 5e-324, 1.0),
            "numerosity": 1 + extra,
            "experience": draw(st.integers(0, 2**32 - 1)),
            "as_size": number("as_size", 1.0, 1048575.99),
            "time_stamp": draw(st.integers(0, 2**32 - 1)),
        })  # fmt: skip
    return {"kind": "accuracy", "config": cfg.to_dict(), "classifiers": classifiers}


@st.composite
def rulesets(draw):
    """Hand-made envelopes that follow the contract: 1-3 modules of random rules, of
    either kind."""
    modules = {}
    for k in range(draw(st.integers(1, 3))):
        if draw(st.booleans()):
            modules[f"m{k}"] = draw(accuracy_module())
            continue
        cb = draw(st.integers(1, 12))
        internal = draw(st.booleans())
        ab = cb if internal else draw(st.integers(1, 8))
        n = draw(st.integers(1, 3))
        pop = draw(st.integers(1, 20))
        cfg = LCSConfig(condition_bits=cb, action_bits=ab, n_conditions=n, population_size=pop,
                        ga_replace=min(10, pop),
                        message_list_size=4 if internal else 1, pass_through=internal,
                        max_strength=draw(st.sampled_from([100.0, 10000.0, 60000.0])))  # fmt: skip
        sym = st.text("01*", min_size=cb, max_size=cb)
        classifiers = []
        for _ in range(pop):
            conds = [draw(sym) for _ in range(n)]
            action = draw(st.text("01*" if internal else "01", min_size=ab, max_size=ab))
            neg = tuple(draw(st.booleans()) for _ in range(n))
            src = tuple(draw(st.booleans()) if internal else False for _ in range(n))
            rule = Rule(tuple(conds), action, neg, internal and draw(st.booleans()), src)
            s = draw(st.floats(cfg.min_strength, cfg.max_strength, allow_nan=False))
            classifiers.append({"rule": str(rule), "strength": s})
        module = {"config": cfg.to_dict(), "classifiers": classifiers}
        if draw(st.booleans()):  # a module written before kinds existed has none
            module = {"kind": "strength", **module}
        modules[f"m{k}"] = module
    extra = {"layout": {"note": draw(st.text(max_size=10)), "n": draw(st.integers(0, 9))}}
    return {"format": "animat-ruleset", "version": 1, "architecture": "test", "modules": modules,
            **extra}  # fmt: skip


def assert_same_up_to_precision(a, b):
    assert {k: v for k, v in a.items() if k != "modules"} == {
        k: v for k, v in b.items() if k != "modules"
    }
    assert list(a["modules"]) == list(b["modules"])
    for name, ma in a["modules"].items():
        mb = b["modules"][name]
        assert ma.get("kind", "strength") == mb["kind"]
        assert list(mb) == ["kind", "config", "classifiers"], "no state"
        assert ma["config"] == mb["config"]
        assert len(ma["classifiers"]) == len(mb["classifiers"])
        for ca, cb in zip(ma["classifiers"], mb["classifiers"], strict=True):
            assert ca["rule"] == cb["rule"]
            if mb["kind"] == "strength":
                assert abs(ca["strength"] - cb["strength"]) <= HALF_STEP
                continue
            assert list(cb) == list(ca)
            for key in ("numerosity", "experience", "time_stamp"):
                assert type(cb[key]) is int and cb[key] == ca[key]
            for key, precision in PRECISION.items():
                if key == "fitness" and 0 < ca[key] < 2.0**-32:
                    assert cb[key] == 2.0**-31, "a positive fitness never packs as 0"
                else:
                    assert abs(ca[key] - cb[key]) <= precision, (key, ca[key], cb[key])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rulesets())
def test_json_bin_json_is_lossless_up_to_the_fixed_point_precision(rs):
    ruleset_from_dict(rs, np.random.default_rng(0))  # a valid rule set by the contract
    blob = pack_ruleset(rs)
    back = unpack(blob)
    assert_same_up_to_precision(rs, back)
    # and through JSON text: bin -> json -> bin is the same binary
    assert pack_ruleset(json.loads(json.dumps(back))) == blob


def test_json_bin_json_gives_back_what_ruleset_to_dict_wrote():
    """Exactly, state aside and strengths on the fixed-point grid: kinds included."""
    rs = lcs_ruleset(5)
    rs["modules"]["lcs"]["classifiers"][0]["strength"] = 12.3456789  # off the grid
    assert rs["modules"]["lcs"]["kind"] == "strength" and "state" in rs["modules"]["lcs"]
    back = unpack(pack_ruleset(rs))
    assert back == quantised(rs)
    assert list(back["modules"]["lcs"]) == ["kind", "config", "classifiers"]
    assert back["modules"]["lcs"]["classifiers"][0]["strength"] != 12.3456789
    ctrl = from_dict(back, np.random.default_rng(0))
    assert ctrl.learners["lcs"].config.population_size == 300


@pytest.mark.parametrize(
    "name,architecture",
    [
        ("light-circle", "Monolithic"),
        ("lcs-controller", "Monolithic"),
        ("two-lights-vectorial", "Vectorial"),
        ("three-switch-two-phase", "Switch"),
    ],
)
def test_rule_sets_written_before_kinds_pack_and_load(name, architecture):
    """Version-1 envelopes from earlier runs (no ``kind``, some with ``inputs``)."""
    rs = json.loads((DATA / f"{name}.json").read_text(encoding="utf-8"))
    assert all("kind" not in m for m in rs["modules"].values())
    back = unpack(pack_ruleset(rs))
    assert back == quantised(rs)
    assert type(from_dict(back, np.random.default_rng(0))).__name__ == architecture


#: A version-1 binary (32-byte descriptors, no kinds), written by the packer before
#: version 2: a vectorial rule set of two 3-classifier modules (zlib, base64).
V1_BINARY = zlib.decompress(
    base64.b64decode("""
eNrtlL2OEzEQx51wIAoQdx0lcgPFCuXIRUKpQKK+AoSEFEXW7K53dySvbWxvciE6dG9AyzPwTrwD9YmvsTeJcgol
5bla/+b779G+Pn/7bsCesYf3GPtl5u8XsgjGISjWnyE7Zt1dxhTWTRDAtucOGx4dDQb3G/p+zLb2/MB+tbGfHP8c
fBky9u3kD/v84QH7Wv4esqtHTxf8B1kH7Pub6yF7cs0+vqI7Ba15YXSFtefT2ZpDEdBokWOg+1nGcyxFYWRVYYFS
Bz4dPT/tqTboZbyPJj3wVhYY/cIq4Z4GuEg3iqI6Jd5MX5iFdCI0TvrGqDJ6TrZ0iaoswCU4HhN1ZlmirkUFUTnC
e8x3uTWWTymamk3SiqIxWFCLvKUeiOsFIUDNpxUoLzNeg7DSoaESk1G6OmkVxBiqh5qaBSV8cFLXoeHT0zQV6iCd
JkMrvYda0iTBdZROYSV382ax6o1YOgn3UUKhD8LjJypG2rSo95x7vbTYKUY1XmTcVJW3Lo2750ojW0FCeB9li+Rl
JNs2dy5tFyDm2qa3Qst6R5LLvuQRgPfxcUxXNzvRLKzatAl8iVpTQULGdipl2gw0vsxuV+l2lf7PKs1J74vggE/X
XMHKdCF+FcY4ei5Iz6c7pWhwU3ZK9v+xXDawQNORkW/+qDzqbbu4LrNZD3l2Nqf0Glq55xeX9zA+/0d8hIcZch57
tuCg9bFVH2AlcqnMMolxSecvEXH1uA==
""")
)


def test_version_1_binaries_still_unpack_as_strength_modules():
    assert struct.unpack_from("<H", V1_BINARY, 4) == (1,)
    back = unpack(V1_BINARY)
    assert back["architecture"] == "vectorial" and list(back["modules"]) == ["light_a", "light_b"]
    got = {n: [(c["rule"], c["strength"]) for c in m["classifiers"]]
           for n, m in back["modules"].items()}  # fmt: skip
    assert got == {
        "light_a": [("~***1;***0 -> 1100", 0.01), ("1*1*;***1 -> 1111", 12.345672607421875),
                    ("1**0;~*10* -> 1110", 9999.5)],
        "light_b": [("*110;**1* -> 0000", 1.0), ("11*1;~*1** -> 1010", 250.125),
                    ("*001;*0** -> 0000", 0.5)],
    }  # fmt: skip
    assert all(m["kind"] == "strength" for m in back["modules"].values())
    assert back["layout"]["modules"][1]["inputs"] == [["light_b", 4]]
    assert type(from_dict(back, np.random.default_rng(0))).__name__ == "Vectorial"
    # repacked, it is a version-2 binary with the same content
    again = pack_ruleset(back)
    assert struct.unpack_from("<H", again, 4) == (FORMAT_VERSION,) and unpack(again) == back


def test_fixed_point_strengths():
    assert strength_to_fixed(1.0) == 65536
    assert strength_to_fixed(0.01) == round(0.01 * 65536)
    with pytest.raises(ValueError, match="Q16.16"):
        strength_to_fixed(70000.0)
    rs = lcs_ruleset(1, population=5, max_strength=100000.0)
    rs["modules"]["lcs"]["classifiers"][0]["strength"] = 70000.0
    with pytest.raises(ValueError, match=r"classifiers\[0\].*Q16.16"):
        pack_ruleset(rs)


def test_strengths_clamp_into_the_modules_bounds():
    rs = lcs_ruleset(1, population=3)
    rs["modules"]["lcs"]["classifiers"][0]["strength"] = 0.01  # min_strength: not a step
    back = unpack(pack_ruleset(rs))
    assert back["modules"]["lcs"]["classifiers"][0]["strength"] == 0.01


def test_binary_is_compact_with_the_header_fields():
    rs = lcs_ruleset(2)
    blob = pack_ruleset(rs)
    magic, version, hsize, total = struct.unpack_from("<4sHHI", blob)
    assert (magic, version, hsize, total) == (b"ANRS", 3, 40, len(blob))
    assert header_crc(blob) == binary_crc(blob)
    assert blob[16:32].rstrip(b"\0") == b"monolithic"
    (meta,) = struct.unpack_from("<I", blob, 36)
    assert check_header(blob) == (3, 1, meta)
    # the module descriptor: name, kind 0 (strength), record size, population, shape, table
    name, kind, reserved, record, pop, shape, offset, size = struct.unpack_from(
        "<16sBBHI8sII", blob, HEADER_SIZE
    )
    assert (name.rstrip(b"\0"), kind, reserved) == (b"lcs", 0, 0)
    # 2 conditions of 1 byte + 1 action byte + 1 flag byte + 4 strength bytes
    assert (record, pop, shape) == (8, 300, bytes([2, 4, 4, 1, 1, 1, 0, 0]))
    assert (offset, size) == (HEADER_SIZE + DESCRIPTOR_SIZE, 300 * 8)
    # version 3: the runtime block between the table and the metadata (monolithic, no
    # coordinator, one layout module, then the module's 30 config numbers)
    at = HEADER_SIZE + DESCRIPTOR_SIZE + 300 * 8
    (block,) = struct.unpack_from("<I", blob, at)
    assert block == 48 + 16 + 8 + 8 * 30
    assert tuple(blob[at + 4 : at + 8]) == (0, 0xFF, 1, 0)
    assert len(blob) == at + block + meta


def _recrc(blob: bytearray) -> bytes:
    struct.pack_into("<I", blob, 12, binary_crc(bytes(blob)))
    return bytes(blob)


def test_an_unknown_learner_kind_is_refused_by_name():
    blob = bytearray(pack_ruleset(lcs_ruleset(1, population=2)))
    blob[HEADER_SIZE + 16] = 2  # no kind has code 2
    with pytest.raises(PackError, match=r"kind code 2 .*\(0 = strength, 1 = accuracy\)") as err:
        unpack(_recrc(blob))
    assert err.value.reason == "bad_layout"


def test_a_table_read_as_the_other_kind_is_refused():
    """The kind byte decides the record layout: a flipped kind never reads a table wrongly."""
    strength = bytearray(pack_ruleset(lcs_ruleset(1, population=2)))
    strength[HEADER_SIZE + 16] = 1
    accuracy = bytearray(pack_ruleset(xcs_ruleset(1, population=20, steps=50)))
    accuracy[HEADER_SIZE + 16] = 0
    for blob in (strength, accuracy):
        with pytest.raises(PackError, match="record layout does not match sizes") as err:
            unpack(_recrc(blob))
        assert err.value.reason == "bad_layout"


@pytest.mark.parametrize(
    "mutate,reason",
    [
        (lambda b: b[:20], "truncated"),
        (lambda b: b"XXXX" + b[4:], "bad_magic"),
        (lambda b: b + b"\0", "bad_size"),
        (lambda b: b[:100] + bytes([b[100] ^ 1]) + b[101:], "crc_mismatch"),
    ],
)
def test_unpack_names_the_failed_check(mutate, reason):
    blob = pack_ruleset(lcs_ruleset(3, population=20))
    with pytest.raises(PackError) as err:
        unpack(mutate(blob))
    assert err.value.reason == reason


def test_names_must_fit_the_header():
    rs = lcs_ruleset(1, population=2)
    rs["architecture"] = "a-very-long-architecture-name"
    with pytest.raises(ValueError, match="16 ASCII"):
        pack_ruleset(rs)


def test_invalid_rule_sets_are_refused_naming_the_field():
    rs = lcs_ruleset(1, population=2)
    rs["modules"]["lcs"]["classifiers"][1]["rule"] = "1x**;**** -> 0101"
    with pytest.raises(ValueError, match=r"classifiers\[1\]"):
        pack_ruleset(rs)
    with pytest.raises(ValueError, match="format"):
        pack_ruleset({**rs, "format": "other"})


# ----------------------------------------------------------------------------------------
# accuracy (XCS) modules
# ----------------------------------------------------------------------------------------

XCS_RS = xcs_ruleset()


def test_accuracy_json_bin_json_gives_back_what_ruleset_to_dict_wrote():
    """Rules, configs, kinds, integers and extra fields exactly; numbers on their grids
    and within the stated precision; no state; and bin -> json -> bin is the same binary."""
    rs = XCS_RS
    mod = rs["modules"]["lcs"]
    assert mod["kind"] == "accuracy" and "state" in mod and len(mod["classifiers"]) > 50
    assert min(c["prediction"] for c in mod["classifiers"]) < 0, "negative predictions too"
    blob = pack_ruleset(rs)
    back = unpack(blob)
    assert back == quantised(rs)
    assert_same_up_to_precision(rs, back)
    assert back["modules"]["lcs"]["classifiers"] != mod["classifiers"], "some numbers rounded"
    assert pack_ruleset(json.loads(json.dumps(back))) == blob
    ctrl = from_dict(back, np.random.default_rng(0))
    xcs = ctrl.learners["lcs"]
    assert type(xcs).__name__ == "XCSClassifierSystem" and xcs.n_micro == 300
    newest = max(c["time_stamp"] for c in mod["classifiers"])
    assert xcs.time == newest, "a deployed XCS's clock resumes at its newest time stamp"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(accuracy_module())
def test_accuracy_numbers_round_trip_to_the_stated_precision(module):
    rs = {"format": "animat-ruleset", "version": 1, "architecture": "test",
          "modules": {"x": module}, "layout": {}}  # fmt: skip
    ruleset_from_dict(rs, np.random.default_rng(0))  # a valid rule set by the contract
    blob = pack_ruleset(rs)
    back = unpack(blob)
    assert_same_up_to_precision(rs, back)
    assert back == quantised(rs)
    assert pack_ruleset(json.loads(json.dumps(back))) == blob


def test_accuracy_record_layout_byte_by_byte():
    cfg = XCSConfig(population_size=10, n_actions=10, payoff_range=3.0)
    c0 = {"rule": "1*0* -> 0101", "prediction": -2.0, "error": 0.5, "fitness": 0.25,
          "numerosity": 3, "experience": 7, "as_size": 2.5, "time_stamp": 42}  # fmt: skip
    c1 = {"rule": "**** -> 1001", "prediction": 1.0 + 2.0**-20, "error": 0.0,
          "fitness": 1e-12, "numerosity": 1, "experience": 0, "as_size": 1.0,
          "time_stamp": 2**32 - 1}  # fmt: skip
    rs = {"format": "animat-ruleset", "version": 1, "architecture": "test",
          "modules": {"lcs": {"kind": "accuracy", "config": cfg.to_dict(),
                              "classifiers": [c0, c1]}}, "layout": {"k": 1}}  # fmt: skip
    blob = pack_ruleset(rs)
    name, kind, reserved, record, pop, shape, offset, size = struct.unpack_from(
        "<16sBBHI8sII", blob, HEADER_SIZE
    )
    assert (name.rstrip(b"\0"), kind, reserved, record, pop) == (b"lcs", 1, 0, 30, 2)
    assert shape == bytes([4, 4, 1, 1, 16, 31, 12, 0])
    assert (offset, size) == (HEADER_SIZE + DESCRIPTOR_SIZE, 60)
    table = blob[offset : offset + size]
    # care 1010 << 4 | value 1000; action 5; Q16.16, Q16.16, Q1.31, Q20.12, integers
    assert table[:30] == bytes([0xA8, 5]) + struct.pack(
        "<iIIIIII", -2 * 65536, 32768, 2**29, 10240, 3, 7, 42
    )
    assert table[30:] == bytes([0x00, 9]) + struct.pack(
        "<iIIIIII", 65536, 0, 1, 4096, 1, 0, 2**32 - 1
    )
    back = unpack(blob)["modules"]["lcs"]["classifiers"]
    assert back[0] == c0, "numbers on the grid come back exactly"
    assert back[1] == {**c1, "prediction": 1.0, "fitness": 2.0**-31}


@pytest.mark.parametrize(
    "field,value,message",
    [
        ("prediction", 32768.0, r"prediction 32768.0 does not fit .*signed Q16.16.*payoffs"),
        ("prediction", -32768.00001, r"prediction .*signed Q16.16"),
        ("error", 65536.0, r"error 65536.0 does not fit .*unsigned Q16.16 errors"),
        ("as_size", 2.0**20, r"as_size .*Q20.12"),
        ("experience", 2**32, r"experience 4294967296 does not fit .*32-bit counts"),
        ("time_stamp", 2**32, r"time_stamp 4294967296 .*subtract one offset"),
    ],
)
def test_accuracy_numbers_that_do_not_fit_are_refused_naming_the_field(field, value, message):
    rs = xcs_ruleset(2, population=40, steps=200)
    del rs["modules"]["lcs"]["state"]  # its clock would have to follow the time stamps
    rs["modules"]["lcs"]["classifiers"][3][field] = value
    ruleset_from_dict(rs, np.random.default_rng(0))  # valid: only the binary cannot hold it
    with pytest.raises(ValueError, match=r"modules\.lcs\.classifiers\[3\]: " + message):
        pack_ruleset(rs)


def test_fitness_rounds_to_nearest_but_a_positive_one_never_to_zero():
    from sim2real.packing import fitness_to_fixed

    assert fitness_to_fixed(1.0) == 2**31 and fitness_to_fixed(0.0) == 0
    assert fitness_to_fixed(0.5 + 2.0**-33) == 2**30
    assert fitness_to_fixed(2.0**-32) == 1 == fitness_to_fixed(5e-324)
    assert fitness_to_fixed(3 * 2.0**-32) == 2  # half-way: to even


def _small_accuracy_binary() -> bytes:
    """3 classifiers of a 4-bit XCS with 10 actions in use and N = 10 (numerosities 2+1+3)."""
    cfg = XCSConfig(population_size=10, n_actions=10, theta_mna=2, payoff_range=3.0)
    rules = ["1*0* -> 0101", "0000 -> 0001", "**** -> 1001"]
    classifiers = [{"rule": r, "prediction": 1.0, "error": 0.0, "fitness": 0.5,
                    "numerosity": n, "experience": 1, "as_size": 3.0, "time_stamp": 1}
                   for r, n in zip(rules, (2, 1, 3), strict=True)]  # fmt: skip
    return pack_ruleset({"format": "animat-ruleset", "version": 1, "architecture": "test",
                         "modules": {"lcs": {"kind": "accuracy", "config": cfg.to_dict(),
                                             "classifiers": classifiers}},
                         "layout": {}})  # fmt: skip


def _poke(blob: bytes, rule: int, at: int, fmt: str, value: int) -> bytes:
    """``blob`` with field ``at`` (offset in the 30-byte record) of record ``rule`` set."""
    b = bytearray(blob)
    struct.pack_into(fmt, b, HEADER_SIZE + DESCRIPTOR_SIZE + 30 * rule + at, value)
    return _recrc(b)


@pytest.mark.parametrize(
    "rule,at,fmt,value,message",
    [
        (0, 0, "<B", 0x01, "module 'lcs' rule 0: bad condition masks"),
        (1, 0, "<B", 0x1F, "module 'lcs' rule 1: bad condition masks"),
        (2, 1, "<B", 12, r"rule 2: action 12 is not in use \(n_actions: actions 0..9\)"),
        (1, 0, "<H", 0x05A8, r"rule 1: repeats rule 0"),
        (0, 10, "<I", 2**31 + 1, r"rule 0: fitness 1.0000000004656613 is above 1"),
        (1, 14, "<I", 4095, r"rule 1: action-set size 0.999755859375 is below 1"),
        (2, 18, "<I", 0, r"rule 2: numerosity 0 is outside 1..10"),
        (2, 18, "<I", 11, r"rule 2: numerosity 11 is outside 1..10"),
        (2, 18, "<I", 8, r"module 'lcs': the numerosities sum to 11, above population_size=10"),
    ],
)
def test_unpack_validates_every_accuracy_record(rule, at, fmt, value, message):
    blob = _small_accuracy_binary()
    assert unpack(blob)["modules"]["lcs"]["classifiers"][1]["rule"] == "0000 -> 0001"
    with pytest.raises(PackError, match=message) as err:
        unpack(_poke(blob, rule, at, fmt, value))
    assert err.value.reason == "invalid_ruleset"


def test_unpack_checks_the_accuracy_shape_and_config():
    blob = _small_accuracy_binary()
    b = bytearray(blob)
    b[HEADER_SIZE + 24 + 5] = 30  # fitness fraction bits
    with pytest.raises(PackError, match="record layout does not match sizes") as err:
        unpack(_recrc(b))
    assert err.value.reason == "bad_layout"
    b = bytearray(blob)
    meta = b.index(b'"population_size":10')
    b[meta : meta + 20] = b'"population_size":2 '  # 2 < the 3 records
    with pytest.raises(PackError, match="3 classifiers exceed population_size=2") as err:
        unpack(_recrc(b))
    assert err.value.reason == "invalid_ruleset"
    b = bytearray(blob)
    meta = b.index(b'"beta":0.2')
    b[meta : meta + 10] = b'"beta":2.0'
    with pytest.raises(PackError, match="config.beta") as err:
        unpack(_recrc(b))
    assert err.value.reason == "invalid_ruleset"


def test_a_fresh_accuracy_module_has_an_empty_table():
    """An XCS starts without classifiers (it covers when it learns): it still deploys."""
    spec = ModuleSpec("lcs", (("light", 4),), "")
    rs = controllers.build("monolithic", [spec], XCSConfig(), np.random.default_rng(0)).to_dict()
    assert rs["modules"]["lcs"]["classifiers"] == []
    blob = pack_ruleset(rs)
    assert struct.unpack_from("<I", blob, HEADER_SIZE + 20) == (0,)
    assert struct.unpack_from("<II", blob, HEADER_SIZE + 32) == (HEADER_SIZE + DESCRIPTOR_SIZE, 0)
    assert unpack(blob) == quantised(rs)


@pytest.mark.parametrize("modules,coordinator", [("strength", "accuracy"),
                                                 ("accuracy", "strength")])  # fmt: skip
def test_mixed_rule_sets_round_trip(modules, coordinator):
    """Strength modules with an accuracy coordinator, and the reverse."""
    kinds = {"strength": LCSConfig(population_size=30, ga_replace=5),
             "accuracy": XCSConfig(population_size=60, payoff_range=3.0)}  # fmt: skip
    specs = [ModuleSpec("light", (("light", 4),), "light"),
             ModuleSpec("heat", (("heat", 4),), "heat")]  # fmt: skip
    ctrl = controllers.build("hierarchical", specs, kinds[modules], np.random.default_rng(3),
                             coordinator=kinds[coordinator])  # fmt: skip
    rng = np.random.default_rng(4)
    for _ in range(300):
        ctrl.decide({"light": int(rng.integers(1, 16)), "heat": int(rng.integers(1, 16))})
        ctrl.reward(float(rng.choice([1.0, -2.0])))
    rs = ctrl.to_dict()
    blob = pack_ruleset(rs)
    back = unpack(blob)
    assert {n: m["kind"] for n, m in back["modules"].items()} == {
        "light": modules, "heat": modules, "coordinator": coordinator}  # fmt: skip
    assert struct.unpack_from("<B", blob, HEADER_SIZE + 2 * DESCRIPTOR_SIZE + 16) == (
        1 if coordinator == "accuracy" else 0,
    )
    assert back == quantised(rs)
    assert_same_up_to_precision(rs, back)
    again = from_dict(back, np.random.default_rng(0))
    assert type(again).__name__ == "Hierarchical" and again.to_dict()["layout"] == rs["layout"]


# ----------------------------------------------------------------------------------------
# C header
# ----------------------------------------------------------------------------------------

C_MAIN = r"""
#include <stdio.h>
#include "ruleset.h"

/* Matching classifiers of module 0 for each 4-bit message, like the LCS's detector match
   (plain, non-negated conditions: any condition satisfied by the single message). */
int main(void) {
    unsigned m, i, j;
    for (m = 0; m < 16; m++) {
        unsigned count = 0;
        unsigned long long total = 0;
        for (i = 0; i < ANIMAT_LCS_POPULATION; i++) {
            int ok = 1;
            for (j = 0; j < ANIMAT_LCS_N_CONDITIONS; j++) {
                int hit = (m & animat_lcs_care[i][j]) == animat_lcs_value[i][j];
                int neg = (animat_lcs_flags[i] >> j) & 1u;
                if (hit == neg) ok = 0;
            }
            if (ok) { count++; total += animat_lcs_strength_q16[i]; }
        }
        printf("%u %u %llu\n", m, count, total);
    }
    printf("crc %08x %u\n", (unsigned)ANIMAT_RULESET_CRC32, (unsigned)animat_ruleset_bin[4]);
    return 0;
}
"""


def _python_matches(rs):
    mod = rs["modules"]["lcs"]
    rows = []
    for m in range(16):
        count, total = 0, 0
        for c in mod["classifiers"]:
            rule = Rule.parse(c["rule"])
            care, value, _, _ = rule.masks()
            ok = all(((m & cc) == vv) != neg for cc, vv, neg in zip(care, value, rule.negated,
                                                                    strict=True))  # fmt: skip
            if ok:
                count += 1
                total += strength_to_fixed(c["strength"])
        rows.append(f"{m} {count} {total}")
    return rows


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine")
def test_c_header_compiles_and_its_tables_match(tmp_path):
    rs = lcs_ruleset(4, p_negation=0.3)
    blob = pack_ruleset(rs)
    (tmp_path / "ruleset.h").write_text(ruleset_to_c(rs))
    (tmp_path / "impl.c").write_text(
        '#define ANIMAT_RULESET_IMPLEMENTATION\n#include "ruleset.h"\n'
    )
    (tmp_path / "main.c").write_text(C_MAIN)
    flags = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"]
    for src in ("impl.c", "main.c"):
        subprocess.run(["cc", *flags, "-c", src], cwd=tmp_path, check=True, capture_output=True)
    subprocess.run(["cc", "impl.o", "main.o", "-o", "check"], cwd=tmp_path, check=True)
    out = subprocess.run([str(tmp_path / "check")], capture_output=True, text=True, check=True)
    lines = out.stdout.strip().splitlines()
    assert lines[:16] == _python_matches(unpack(blob))
    assert lines[16] == f"crc {header_crc(blob):08x} {FORMAT_VERSION}"


C_ACCURACY_MAIN = r"""
#include <stdio.h>
#include "ruleset.h"

#define N_ACT (1 << ANIMAT_LCS_ACTION_BITS)

/* The prediction array of module 0 for each message, as XCS computes it (the fitness-
   weighted mean prediction per action of the match set, sums in population order), and
   the action a frozen XCS takes (the best; ties to the lowest action). */
int main(void) {
    unsigned m, i, a;
    const double p_one = (double)(1ul << ANIMAT_PREDICTION_FRAC_BITS);
    const double f_one = (double)(1ul << ANIMAT_FITNESS_FRAC_BITS);
    for (m = 0; m < (1u << ANIMAT_LCS_CONDITION_BITS); m++) {
        double num[N_ACT], den[N_ACT], best_value = 0.0;
        unsigned count[N_ACT];
        int best = -1;
        for (a = 0; a < N_ACT; a++) { num[a] = 0.0; den[a] = 0.0; count[a] = 0; }
        for (i = 0; i < ANIMAT_LCS_POPULATION; i++) {
            if ((m & animat_lcs_care[i]) == animat_lcs_value[i]) {
                double p = animat_lcs_prediction_q16[i] / p_one;
                double f = animat_lcs_fitness_q31[i] / f_one;
                a = animat_lcs_action[i];
                num[a] += p * f;
                den[a] += f;
                count[a]++;
            }
        }
        printf("%u", m);
        for (a = 0; a < N_ACT; a++) {
            double v;
            if (count[a] == 0) { printf(" nan"); continue; }
            v = den[a] != 0.0 ? num[a] / den[a] : num[a];
            printf(" %.17g", v);
            if (best < 0 || v > best_value) { best = (int)a; best_value = v; }
        }
        printf(" best %d\n", best);
    }
    printf("micro %u kind %d\n", (unsigned)ANIMAT_LCS_MICRO, ANIMAT_LCS_KIND);
    return 0;
}
"""

CC_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"]


def _compile(tmp_path: Path, header: str, main_c: str) -> str:
    """Compile the header's implementation and ``main_c`` warning-free; run; its stdout."""
    (tmp_path / "ruleset.h").write_text(header)
    (tmp_path / "impl.c").write_text(
        '#define ANIMAT_RULESET_IMPLEMENTATION\n#include "ruleset.h"\n'
    )
    (tmp_path / "main.c").write_text(main_c)
    for src in ("impl.c", "main.c"):
        subprocess.run(["cc", *CC_FLAGS, "-ffp-contract=off", "-c", src], cwd=tmp_path,
                       check=True, capture_output=True)  # fmt: skip
    subprocess.run(["cc", "impl.o", "main.o", "-o", "check"], cwd=tmp_path, check=True)
    return subprocess.run(
        [str(tmp_path / "check")], capture_output=True, text=True, check=True
    ).stdout


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine")
def test_c_header_of_an_accuracy_module_decides_as_the_xcs(tmp_path):
    """Firmware reading the header's tables computes XCS's prediction array bit for bit
    and takes the frozen XCS's action, for every message."""
    blob = pack_ruleset(XCS_RS)
    header = ruleset_to_c(blob)
    assert "#define ANIMAT_LCS_KIND ANIMAT_KIND_ACCURACY" in header
    assert "#define ANIMAT_LCS_CFG_PAYOFF_RANGE 3.0" in header
    assert '#define ANIMAT_LCS_CFG_SELECTION "tournament"' in header
    lines = _compile(tmp_path, header, C_ACCURACY_MAIN).strip().splitlines()
    xcs = from_dict(unpack(blob), np.random.default_rng(0)).learners["lcs"]
    xcs.learning = False
    for m in range(16):
        *values, word, best = lines[m].split()[1:]
        action = xcs.step([m])
        assert word == "best" and int(best) == (action if xcs.n_matched else -1)
        got = [float(v) for v in values]
        want = xcs.prediction_array()
        assert [math.isnan(v) for v in got] == [math.isnan(v) for v in want]
        assert [v for v in got if v == v] == [v for v in want if v == v], m
    micro = sum(c["numerosity"] for c in XCS_RS["modules"]["lcs"]["classifiers"])
    assert lines[16] == f"micro {micro} kind 1"


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine")
def test_c_header_of_a_mixed_rule_set_compiles_clean(tmp_path):
    """Strength modules and a fresh (empty) accuracy coordinator; extreme numbers."""
    specs = [ModuleSpec("light", (("light", 4),), "light"),
             ModuleSpec("heat", (("heat", 4),), "heat")]  # fmt: skip
    rs = controllers.build("hierarchical", specs, LCSConfig(population_size=20, ga_replace=5),
                           np.random.default_rng(0), coordinator=XCSConfig()).to_dict()  # fmt: skip
    assert rs["modules"]["coordinator"]["classifiers"] == []
    rs["modules"]["x"] = {
        "kind": "accuracy",
        "config": XCSConfig(
            condition_bits=20, action_bits=12, population_size=5, theta_mna=1
        ).to_dict(),
        "classifiers": [{"rule": "1" * 20 + " -> " + "1" * 12, "prediction": -32768.0,
                         "error": 65535.99998, "fitness": 1.0, "numerosity": 5,
                         "experience": 2**32 - 1, "as_size": 1048575.9998,
                         "time_stamp": 2**32 - 1}],
    }  # fmt: skip
    header = ruleset_to_c(rs)
    assert "#define ANIMAT_COORDINATOR_POPULATION 0" in header
    assert "const int32_t animat_x_prediction_q16[1] = {\n    (-2147483647 - 1)," in header
    main_c = (
        '#include <stdio.h>\n#include "ruleset.h"\nint main(void) {\n'
        '    printf("%u %u %ld %lu %u\\n", (unsigned)ANIMAT_LIGHT_POPULATION,\n'
        "           (unsigned)animat_light_strength_q16[0], (long)animat_x_prediction_q16[0],\n"
        "           (unsigned long)animat_x_time_stamp[0], (unsigned)animat_x_action[0]);\n"
        "    return ANIMAT_COORDINATOR_KIND == ANIMAT_KIND_ACCURACY ? 0 : 1;\n}\n"
    )
    out = _compile(tmp_path, header, main_c).split()
    strength = strength_to_fixed(rs["modules"]["light"]["classifiers"][0]["strength"])
    assert out == ["20", str(strength), str(-(2**31)), str(2**32 - 1), "4095"]


def test_c_header_needs_an_identifier_prefix():
    with pytest.raises(ValueError, match="C identifier"):
        ruleset_to_c(lcs_ruleset(1, population=2), prefix="9bad-")


# ----------------------------------------------------------------------------------------
# animat export
# ----------------------------------------------------------------------------------------


def test_cli_export_json_bin_c_round_trip(tmp_path, capsys):
    src = tmp_path / "ruleset.json"
    rs = lcs_ruleset(6)
    src.write_text(json.dumps(rs))
    assert main(["export", str(src), "--format", "bin", "-o", str(tmp_path / "rs.bin")]) == 0
    assert main(["export", str(tmp_path / "rs.bin"), "-o", str(tmp_path / "back.json")]) == 0
    assert main(["export", str(src), "-o", str(tmp_path / "rs.h")]) == 0
    out = capsys.readouterr().out
    blob = pack_ruleset(rs)
    assert f"(bin, {len(blob)} bytes)" in out and f"CRC-32 0x{header_crc(blob):08x}" in out
    back = json.loads((tmp_path / "back.json").read_text())
    assert_same_up_to_precision(unpack(pack_ruleset(rs)), back)
    assert (tmp_path / "rs.bin").read_bytes() == pack_ruleset(rs)
    assert "#define ANIMAT_RULESET_CRC32" in (tmp_path / "rs.h").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "back.json",
        "rs.bin",
        "rs.h",
        "ruleset.json",
    ], "no temporary files left behind"
    assert load_ruleset(tmp_path / "rs.bin") == back


def test_cli_export_mistakes_exit_2_with_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.json").write_text(json.dumps(lcs_ruleset(1, population=2)))
    assert main(["export", "r.json", "-o", "x.txt"]) == 2
    err = capsys.readouterr().err.strip()
    assert "cannot tell the format" in err and len(err.splitlines()) == 1
    with pytest.raises(SystemExit) as exc:
        main(["export", "r.json", "--format", "hex", "-o", "x.bin"])
    assert exc.value.code == 2


def test_cli_export_bad_input_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    rs = lcs_ruleset(1, population=2)
    rs["modules"]["lcs"]["classifiers"][0]["strength"] = "strong"
    bad.write_text(json.dumps(rs))
    assert main(["export", str(bad), "-o", str(tmp_path / "o.bin")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("animat: error:") and "strength" in err and len(err.splitlines()) == 1
    (tmp_path / "junk.json").write_text("{not json")
    assert main(["export", str(tmp_path / "junk.json"), "-o", str(tmp_path / "o.bin")]) == 2
    assert main(["export", str(tmp_path / "none.json"), "-o", str(tmp_path / "o.bin")]) == 2
    assert not (tmp_path / "o.bin").exists()


def test_cli_export_an_accuracy_rule_set_in_every_format(tmp_path, capsys):
    src = tmp_path / "ruleset.json"
    src.write_text(json.dumps(XCS_RS))
    blob = pack_ruleset(XCS_RS)
    n = len(XCS_RS["modules"]["lcs"]["classifiers"])
    assert main(["export", str(src), "--format", "bin", "-o", str(tmp_path / "rs.bin")]) == 0
    assert main(["export", str(tmp_path / "rs.bin"), "--format", "json",
                 "-o", str(tmp_path / "back.json")]) == 0  # fmt: skip
    assert main(["export", str(tmp_path / "back.json"), "--format", "c", "--prefix", "bot",
                 "-o", str(tmp_path / "rs.h")]) == 0  # fmt: skip
    out = capsys.readouterr().out.splitlines()
    assert out[0] == (
        f"wrote {tmp_path / 'rs.bin'} (bin, {len(blob)} bytes): monolithic, 1 module(s) "
        f"(accuracy), {n} classifiers, CRC-32 0x{header_crc(blob):08x}"
    )
    assert all(f"CRC-32 0x{header_crc(blob):08x}" in line for line in out)
    assert (tmp_path / "rs.bin").read_bytes() == blob
    back = json.loads((tmp_path / "back.json").read_text())
    assert back == unpack(blob) == quantised(XCS_RS)
    header = (tmp_path / "rs.h").read_text()
    assert "#define BOT_LCS_KIND BOT_KIND_ACCURACY" in header
    assert f"const int32_t bot_lcs_prediction_q16[{n}]" in header


@pytest.mark.parametrize(
    "field,value,message",
    [
        ("fitness", 1.5, "fitness: 1.5 lies outside [0.0, 1.0]"),
        ("fitness", 0.0, "fitness: must be > 0"),
        ("as_size", 0.25, "as_size: 0.25 lies outside [1.0, inf]"),
        ("numerosity", 0, "numerosity: 0 is out of range"),
        ("rule", "1*0* -> 01*1", "'*' in the action"),
    ],
)
def test_cli_export_accuracy_mistakes_exit_2_with_one_line(tmp_path, capsys, field, value,
                                                           message):  # fmt: skip
    rs = json.loads(json.dumps(XCS_RS))
    del rs["modules"]["lcs"]["state"]
    rs["modules"]["lcs"]["classifiers"][0][field] = value
    (tmp_path / "r.json").write_text(json.dumps(rs))
    for fmt in ("json", "bin", "c"):
        out = tmp_path / f"o.{fmt}"
        assert main(["export", str(tmp_path / "r.json"), "--format", fmt, "-o", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("animat: error:") and len(err.splitlines()) == 1, err
        assert message in err and "classifiers[0]" in err, err
        assert not out.exists()


def test_cli_export_refuses_a_corrupt_accuracy_binary(tmp_path, capsys):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(_poke(_small_accuracy_binary(), 2, 18, "<I", 0))
    assert main(["export", str(bad), "-o", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "animat: error: module 'lcs' rule 2: numerosity 0 is outside 1..10 (population_size)"
    )
    assert not (tmp_path / "o.json").exists()
