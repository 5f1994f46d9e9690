"""Rule-set export: json -> bin -> json round trip, fixed-point precision, C header, CLI."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from animat.cli import main
from controllers import LCSConfig, LCSController, Rule, ruleset_from_dict
from sim2real import STRENGTH_STEP, PackError, load_ruleset, pack_ruleset, ruleset_to_c
from sim2real import unpack_ruleset as unpack
from sim2real.packing import check_header, strength_to_fixed

HALF_STEP = STRENGTH_STEP / 2


def lcs_ruleset(seed=0, population=300, **cfg):
    cfg.setdefault("ga_replace", min(10, population))
    config = LCSConfig(condition_bits=4, action_bits=4, population_size=population, **cfg)
    return LCSController(("light",), rng=np.random.default_rng(seed), config=config).to_dict()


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
        modules[f"m{k}"] = {"config": cfg.to_dict(), "classifiers": classifiers}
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


def test_a_trained_rule_set_round_trips_and_loads():
    rs = lcs_ruleset(5)
    back = unpack(pack_ruleset(rs))
    assert_same_up_to_precision({**rs, "modules": {"lcs": {
        k: v for k, v in rs["modules"]["lcs"].items() if k != "state"}}}, back)  # fmt: skip
    ctrl = LCSController.from_dict(back, np.random.default_rng(0))
    assert ctrl.lcs.config.population_size == 300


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
    assert (magic, version, hsize, total) == (b"ANRS", 1, 40, len(blob))
    assert blob[16:32].rstrip(b"\0") == b"monolithic"
    # 300 rules x (2 conditions of 1 byte + 1 action byte + 1 flag byte + 4 strength bytes)
    (meta,) = struct.unpack_from("<I", blob, 36)
    assert len(blob) - meta - 40 - 32 == 300 * 8
    assert check_header(blob) == (1, meta)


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
    assert lines[16] == f"crc {struct.unpack_from('<I', blob, 12)[0]:08x} 1"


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
    assert "bin, 3" in out and "CRC-32 0x" in out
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
