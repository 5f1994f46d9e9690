"""Rule-set export: json -> bin -> json round trip, fixed-point precision, C header, CLI."""

from __future__ import annotations

import base64
import json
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
DATA = Path(__file__).resolve().parent / "data" / "rulesets_v1"


def lcs_ruleset(seed=0, population=300, **cfg):
    """A fresh monolithic light rule set, as ``ruleset_to_dict`` writes it."""
    cfg.setdefault("ga_replace", min(10, population))
    config = LCSConfig(population_size=population, **cfg)
    spec = ModuleSpec("lcs", (("light", 4),), "")
    return controllers.build("monolithic", [spec], config, np.random.default_rng(seed)).to_dict()


def quantised(rs):
    """What a binary gives back of ``rs``: every module with its kind, without its state,
    strengths on the fixed-point grid and clamped into the module's bounds."""
    modules = {}
    for name, mod in rs["modules"].items():
        lo, hi = mod["config"]["min_strength"], mod["config"]["max_strength"]

        def grid(s, lo=lo, hi=hi):
            return min(max(strength_to_fixed(s) * STRENGTH_STEP, lo), hi)

        classifiers = [{"rule": c["rule"], "strength": grid(c["strength"])}
                       for c in mod["classifiers"]]  # fmt: skip
        modules[name] = {"kind": mod.get("kind", "strength"), "config": mod["config"],
                         "classifiers": classifiers}  # fmt: skip
    return {**rs, "modules": modules}


@st.composite
def rulesets(draw):
    """Hand-made envelopes that follow the contract: 1-3 modules of random rules."""
    modules = {}
    for k in range(draw(st.integers(1, 3))):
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
        assert ma.get("kind", "strength") == mb["kind"] == "strength"
        assert ma["config"] == mb["config"]
        assert len(ma["classifiers"]) == len(mb["classifiers"])
        for ca, cb in zip(ma["classifiers"], mb["classifiers"], strict=True):
            assert ca["rule"] == cb["rule"]
            assert abs(ca["strength"] - cb["strength"]) <= HALF_STEP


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
    assert (magic, version, hsize, total) == (b"ANRS", 2, 40, len(blob))
    assert header_crc(blob) == binary_crc(blob)
    assert blob[16:32].rstrip(b"\0") == b"monolithic"
    (meta,) = struct.unpack_from("<I", blob, 36)
    assert check_header(blob) == (2, 1, meta)
    # the module descriptor: name, kind 0 (strength), record size, population, shape, table
    name, kind, reserved, record, pop, shape, offset, size = struct.unpack_from(
        "<16sBBHI8sII", blob, HEADER_SIZE
    )
    assert (name.rstrip(b"\0"), kind, reserved) == (b"lcs", 0, 0)
    # 2 conditions of 1 byte + 1 action byte + 1 flag byte + 4 strength bytes
    assert (record, pop, shape) == (8, 300, bytes([2, 4, 4, 1, 1, 1, 0, 0]))
    assert (offset, size) == (HEADER_SIZE + DESCRIPTOR_SIZE, 300 * 8)
    assert len(blob) == HEADER_SIZE + DESCRIPTOR_SIZE + 300 * 8 + meta


def _recrc(blob: bytearray) -> bytes:
    struct.pack_into("<I", blob, 12, binary_crc(bytes(blob)))
    return bytes(blob)


def test_an_unknown_learner_kind_is_refused_by_name():
    blob = bytearray(pack_ruleset(lcs_ruleset(1, population=2)))
    blob[HEADER_SIZE + 16] = 1  # the kind code reserved for accuracy
    with pytest.raises(PackError, match="kind code 1") as err:
        unpack(_recrc(blob))
    assert err.value.reason == "bad_layout"


def test_only_strength_modules_pack():
    """An accuracy (XCS) module is a valid rule set the binary does not carry yet."""
    xcs = pytest.importorskip("controllers.xcs_config")
    spec = ModuleSpec("lcs", (("light", 4),), "")
    cfg = xcs.XCSConfig(population_size=20)
    rs = controllers.build("monolithic", [spec], cfg, np.random.default_rng(0)).to_dict()
    assert rs["modules"]["lcs"]["kind"] == "accuracy"
    with pytest.raises(ValueError, match="'accuracy' module does not fit the binary yet"):
        pack_ruleset(rs)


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
