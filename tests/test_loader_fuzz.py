"""Fuzzing every loader a user can reach (issue 11, target "Loaders").

Random and mutated inputs go to: the rule-set JSON and binary loaders
(``sim2real.load_ruleset`` on files, dicts and bytes; ``unpack_ruleset``),
``ClassifierSystem.from_dict``, ``XCSClassifierSystem.from_dict``,
``controllers.ruleset_from_dict`` and ``controllers.from_dict`` (every architecture), the
export command's loading path (``animat.export.export_ruleset`` and ``animat export``), the
loading path of ``animat hil --ruleset`` (up to the episode, which is not run), replay's
reading of a run's files (``read_episode``, ``replay``) and ``animat view``'s checks of its
arguments (the viewer is not started). The seeds are small rule sets of every architecture
and both learner kinds, the real rule sets of ``tests/data/rulesets_v1`` (their JSON and
their binaries), episode files of real runs, and random bytes. Binaries are mutated in
their header, descriptors, tables and metadata, and their sizes and CRC are fixed up most of
the time, so the mutations reach the checks behind the CRC.

The only exceptions allowed are the documented ones: ``ValueError`` (``PackError``,
``ConfigError`` and ``ViewerError`` are ValueErrors), ``TypeError``, ``FileNotFoundError``
and ``PermissionError``; the CLI answers 0, or 2 with one line on stderr.

The normal suite runs a small size (a few seconds); ``pytest -m slow`` runs 250,000 inputs.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import struct
import time
import traceback
import zlib
from pathlib import Path

import numpy as np
import pytest

from animat.cli import main
from controllers import LCSConfig, ModuleSpec, XCSConfig, build, from_dict, ruleset_from_dict
from controllers.lcs import ClassifierSystem
from controllers.xcs import XCSClassifierSystem
from sim2real.packing import HEADER_SIZE, load_ruleset, pack_ruleset, unpack_ruleset

DATA = Path(__file__).resolve().parent / "data" / "rulesets_v1"
ALLOWED = (ValueError, TypeError, FileNotFoundError, PermissionError)
REAL = [
    "light-circle",
    "heat-light",
    "three-switch-two-phase",
    "two-lights-vectorial",
    "lcs-controller",
]


class Reached(Exception):
    """Raised in place of an episode: the command got through its loading path."""


# ---------------------------------------------------------------------------------------
# seeds
# ---------------------------------------------------------------------------------------


def small_rulesets() -> list[dict]:
    """Small trained rule sets: every architecture, both kinds, both coordinator kinds."""
    light = ModuleSpec("light", (("light", 4),), "light")
    heat = ModuleSpec("danger", (("heat", 4),), "heat")
    out = []
    for k, arch in enumerate(("monolithic", "vectorial", "hierarchical", "switch")):
        specs = [light] if arch == "monolithic" else [light, heat]
        for base, coord in (
            (
                LCSConfig(population_size=6, ga_replace=2, ga_period=5),
                XCSConfig(population_size=20),
            ),
            (XCSConfig(population_size=20), LCSConfig(population_size=6, ga_replace=2)),
        ):
            rng = np.random.default_rng(k)
            ctrl = build(arch, specs, base, rng, coordinator=coord)
            for t in range(12):
                ctrl.decide({"light": int(rng.integers(1, 16)), "heat": int(rng.integers(0, 16))})
                ctrl.reward(1.0 if t % 3 else -1.0)
            rs = ctrl.to_dict()
            rs["made_for"] = {
                "preset": "heat-light",
                "world": "heat-light",
                "inputs": [["light", 4], ["heat", 4]],
            }
            out.append(json.loads(json.dumps(rs)))
    return out


def real_rulesets() -> list[dict]:
    return [json.loads((DATA / f"{n}.json").read_text()) for n in REAL]


# ---------------------------------------------------------------------------------------
# mutations
# ---------------------------------------------------------------------------------------

TOKENS = [
    '"',
    ",",
    "[",
    "]",
    "{",
    "}",
    ":",
    "1e999",
    "NaN",
    "-Infinity",
    "Infinity",
    "null",
    "true",
    "\x00",
    "\ufeff",
    "9" * 400,
    "-0",
    "1.5",
    '"x"',
    "[[[[",
    "]]]]",
    "\\u0000",
    "\\ud800",
    "\xff",
]
CSV_TOKENS = [
    "10001",
    "1" * 30,
    ",",
    "\n",
    '"',
    "nan",
    "inf",
    "-1e308",
    "\r",
    "\x00",
    "2",
    "-1",
    "99999999999999999999",
    "0b11",
    " 1",
    "1_0",
    "\xe9",
    "x" * 300,
]


def deep(depth: int, kind: str = "list"):
    """A value nested ``depth`` deep (built without recursion)."""
    v: object = 0
    for _ in range(depth):
        v = [v] if kind == "list" else {"a": v}
    return v


def rand_value(rng: np.random.Generator, level: int = 0):
    """A random JSON-like value (sometimes nested, sometimes extreme)."""
    r = int(rng.integers(0, 24))
    if r == 0:
        return int(rng.integers(-(2**62), 2**62))
    if r == 1:
        return [0, 1, -1, 2**31, 2**32, 2**64, 10**30, 65535, 65536][int(rng.integers(0, 9))]
    if r == 2:
        return [float("inf"), float("-inf"), float("nan"), -0.0, 1e308, 5e-324, 0.5, 1e-9][
            int(rng.integers(0, 8))
        ]
    if r == 3:
        return float(rng.normal() * 10 ** int(rng.integers(0, 8)))
    if r == 4:
        n = int(rng.integers(0, 12))
        return "".join(rng.choice(list("01*#;~@-> =x")) for _ in range(n))
    if r == 5:
        return [
            "",
            "x" * 17,
            "strength",
            "accuracy",
            "monolithic",
            "switch",
            "coordinator",
            "1*0* -> 0101",
            "*1*;011 -> 0101",
            "light",
            "heat",
            "\u00e9\u4e2d",
            "\x00",
            "lcs",
            "hierarchical",
            "vectorial",
        ][int(rng.integers(0, 16))]
    if r == 6:
        return bool(rng.integers(0, 2))
    if r == 7:
        return None
    if r == 8:
        return deep(
            int(rng.choice([10, 63, 64, 65, 200, 990, 5000, 50_000])),
            "list" if rng.integers(0, 2) else "dict",
        )
    if r in (9, 10) and level < 3:
        return [rand_value(rng, level + 1) for _ in range(int(rng.integers(0, 5)))]
    if r in (11, 12) and level < 3:
        keys = [
            "rule",
            "strength",
            "config",
            "classifiers",
            "state",
            "kind",
            "inputs",
            "name",
            "modules",
            "params",
            "x",
            "prediction",
            "numerosity",
        ]
        return {
            str(rng.choice(keys)): rand_value(rng, level + 1)
            for _ in range(int(rng.integers(0, 4)))
        }
    return int(rng.integers(-3, 70))


def paths(obj) -> list[tuple]:
    """Every path into a JSON tree, 8 levels deep at most (iteratively), the root included."""
    out, stack = [], [((), obj)]
    while stack:
        p, o = stack.pop()
        out.append(p)
        if len(p) >= 8:  # not into the deep values the fuzzer itself inserted
            continue
        if isinstance(o, dict):
            stack.extend(((*p, k), v) for k, v in o.items())
        elif isinstance(o, list):
            stack.extend(((*p, i), v) for i, v in enumerate(o))
    return out


def mutate_tree(obj, rng: np.random.Generator, n: int | None = None):
    """1-4 random edits of a (copied) JSON tree: set, delete, insert, retype or graft."""
    obj = json.loads(json.dumps(obj))
    for _ in range(n or int(rng.integers(1, 5))):
        ps = paths(obj)
        # favour the small, meaningful parts: layout, configs, the first classifiers, extras
        p = ps[int(rng.integers(0, len(ps)))]
        if rng.random() < 0.5:
            cand = [
                q
                for q in ps
                if any(k in ("layout", "config", "made_for", "state", "inputs") for k in q)
                or (len(q) >= 4 and q[3] in (0, 1))
            ]
            if cand:
                p = cand[int(rng.integers(0, len(cand)))]
        if not p:
            if rng.random() < 0.1:
                obj = rand_value(rng)
            continue
        parent = obj
        for k in p[:-1]:
            parent = parent[k]
        key = p[-1]
        action = int(rng.integers(0, 6))
        if action == 0:
            del parent[key]
        elif action == 1 and isinstance(parent, dict):
            key = rand_value(rng) if rng.random() < 0.3 else "extra"
            parent[key if isinstance(key, str | int | float | bool) else "x"] = rand_value(rng)
        elif action == 2 and isinstance(parent, list):
            parent.insert(int(key), rand_value(rng))
        elif action == 3:  # graft another subtree of the same document
            q = ps[int(rng.integers(0, len(ps)))]
            src = obj
            for k in q:
                src = src[k]
            if q[: len(p)] != p and p[: len(q)] != q:  # neither inside the other
                with contextlib.suppress(RecursionError, ValueError):  # too deep to copy: skip
                    parent[key] = json.loads(json.dumps(src))  # a copy: no cycles
        elif action == 4:  # nudge a number or a string
            v = parent[key]
            if isinstance(v, bool) or v is None:
                parent[key] = not v
            elif isinstance(v, int | float):
                parent[key] = v + [1, -1, 0.5, 1e6, -1e6][int(rng.integers(0, 5))]
            elif isinstance(v, str) and v:
                i = int(rng.integers(0, len(v)))
                parent[key] = v[:i] + str(rng.choice(list("01*#;~@-> x"))) + v[i + 1 :]
            else:
                parent[key] = rand_value(rng)
        else:
            parent[key] = rand_value(rng)
    return obj


def to_text(obj) -> str:
    """JSON text of a tree; one nested too deep for the encoder becomes a 50,000-deep list."""
    try:
        return json.dumps(obj)
    except RecursionError:
        return '{"format": "animat-ruleset", "x": ' + "[" * 50_000 + "]" * 50_000 + "}"


def mutate_bytes(data: bytes, rng: np.random.Generator, tokens: list[str]) -> bytes:
    """1-3 byte-level edits: flips, deletions, duplications, token insertions, truncation."""
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        n = len(b)
        r = int(rng.integers(0, 6))
        i = int(rng.integers(0, n + 1))
        if r == 0 and n:
            b[min(i, n - 1)] = int(rng.integers(0, 256))
        elif r == 1 and n:
            j = min(n, i + int(rng.integers(1, 64)))
            del b[i:j]
        elif r == 2 and n:
            j = min(n, i + int(rng.integers(1, 64)))
            b[i:i] = b[i:j]
        elif r == 3:
            b[i:i] = str(rng.choice(tokens)).encode("utf-8", "surrogatepass")
        elif r == 4:
            del b[i:]
        else:
            b[i:i] = rng.integers(0, 256, int(rng.integers(1, 16)), dtype=np.uint8).tobytes()
    return bytes(b)


def fix_binary(b: bytearray, rng: np.random.Generator) -> bytes:
    """Make the header's total size and CRC agree with the bytes (most of the time)."""
    if len(b) >= HEADER_SIZE:
        if rng.random() < 0.8:
            struct.pack_into("<I", b, 8, len(b))
        if rng.random() < 0.9:
            struct.pack_into("<I", b, 12, 0)
            struct.pack_into("<I", b, 12, zlib.crc32(bytes(b)))
    return bytes(b)


def mutate_binary(blob: bytes, rng: np.random.Generator) -> bytes:
    """A packed rule set mutated in its fields, tables or metadata; sizes and CRC fixed."""
    b = bytearray(blob)
    r = int(rng.integers(0, 5))
    if r == 0:  # a header or descriptor field set to an extreme value
        fmt = str(rng.choice(["<B", "<H", "<I"]))
        size = struct.calcsize(fmt)
        end = min(len(b), HEADER_SIZE + 40 * 4) - size
        pos = int(rng.integers(4, max(5, end)))
        val = int(rng.choice([0, 1, 2, 3, 0xFF, 0xFFFF, 0xFFFFFFFF, int(rng.integers(0, 2**31))]))
        struct.pack_into(fmt, b, pos, val & ((1 << (8 * size)) - 1))
    elif r == 1:  # the metadata JSON mutated as a tree (configs, extra: layout, made_for)
        meta_size = struct.unpack_from("<I", b, 36)[0]
        head, meta = bytes(b[: len(b) - meta_size]), json.loads(b[len(b) - meta_size :])
        if rng.random() < 0.15:
            new = b'{"configs":' + b"[" * 50_000 + b"]" * 50_000 + b',"extra":{}}'
        else:
            new = to_text(mutate_tree(meta, rng)).encode()
        b = bytearray(head + new)
        struct.pack_into("<I", b, 36, len(new))
    elif r == 2:  # table bytes flipped
        for _ in range(int(rng.integers(1, 6))):
            b[int(rng.integers(HEADER_SIZE, len(b)))] ^= 1 << int(rng.integers(0, 8))
    else:
        b = bytearray(mutate_bytes(bytes(b), rng, TOKENS))
    return fix_binary(b, rng)


# ---------------------------------------------------------------------------------------
# the harness
# ---------------------------------------------------------------------------------------


class Fuzz:
    """Runs targets, counting inputs per target and keeping the undocumented exceptions."""

    def __init__(self):
        self.counts: dict[str, int] = {}
        self.failures: list[str] = []

    def call(self, target: str, fn, *args, **kw):
        self.counts[target] = self.counts.get(target, 0) + 1
        try:
            return fn(*args, **kw)
        except ALLOWED:
            return None
        except Reached:
            return None
        except BaseException as exc:  # noqa: BLE001 - the point of the fuzzer
            if isinstance(exc, KeyboardInterrupt):
                raise
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            self.failures.append(
                f"{target}: {type(exc).__name__}: {str(exc)[:200]} at {tb.filename}:{tb.lineno}"
            )
            return None

    def cli(self, target: str, argv: list[str]) -> None:
        """``animat ARGV`` in-process: exit 0, or 2 with one line on stderr."""
        self.counts[target] = self.counts.get(target, 0) + 1
        err = io.StringIO()
        by_argparse = False
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = main(argv)
        except Reached:
            return
        except SystemExit as exc:  # argparse's own refusal ("invalid int value"): exit 2
            code, by_argparse = exc.code, True
        except BaseException as exc:  # noqa: BLE001
            if isinstance(exc, KeyboardInterrupt):
                raise
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            self.failures.append(
                f"{target} {argv[:2]}: {type(exc).__name__}: {str(exc)[:200]} "
                f"at {tb.filename}:{tb.lineno}"
            )
            return
        lines = err.getvalue().splitlines()
        if code == 0 or (by_argparse and code == 2 and lines[-1].startswith(f"animat {argv[0]}:")):
            return  # 0, or argparse's usage line and its one error line
        if code != 2 or len(lines) != 1 or not lines[0].startswith("animat: error: "):
            self.failures.append(f"{target} {argv[:2]}: exit {code}, stderr {lines[:3]}")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """Seeds: small and real rule sets, their binaries, two real runs' files, a recording."""
    from animat.recording import Recorder
    from animat.runner import run_episode

    runs = tmp_path_factory.mktemp("runs")
    small = small_rulesets()
    real = real_rulesets()
    episodes = []
    for preset in ("light-circle", "heat-light"):
        out = runs / preset
        run_episode(
            preset, cycles=12, seed=0, controller="random", out_dir=str(out), progress=False
        )
        episodes.append(((out / "episode.csv").read_bytes(), (out / "metrics.json").read_bytes()))
    rrd = runs / "seed.rrd"
    run_episode(
        "light-circle",
        cycles=5,
        seed=0,
        controller="random",
        progress=False,
        hooks=[Recorder(rrd, name="light-circle", cycles=5, controller="random")],
    )
    return {
        "small": small,
        "real": real,
        "small_bin": [pack_ruleset(r) for r in small],
        "real_bin": [pack_ruleset(r) for r in real],
        "episodes": episodes,
        "rrd": rrd.read_bytes(),
    }


def run_fuzz(corpus, n: int, seed: int, tmp: Path, monkeypatch) -> Fuzz:
    """``n`` fuzzed inputs spread over every loader."""
    import animat.runner
    from animat import viewer
    from animat.episode_csv import read_episode
    from animat.export import export_ruleset
    from animat.hil import check_ruleset_fits
    from animat.recording import replay

    def no_episode(*a, **k):
        raise Reached

    monkeypatch.setattr(animat.runner, "run_episode", no_episode)  # hil stops before its bus
    monkeypatch.setattr(viewer, "_run", lambda cmd, on_ready: 0)  # view never starts a viewer
    monkeypatch.setattr(viewer, "check_version", lambda binary: "0.41")
    rng = np.random.default_rng(seed)
    fz = Fuzz()
    src, out = tmp / "in", tmp / "out"
    src.mkdir(exist_ok=True)
    out.mkdir(exist_ok=True)
    rs_path = src / "rules.json"
    run_dir = src / "run"
    run_dir.mkdir(exist_ok=True)
    rrd = src / "rec.rrd"

    def pick_ruleset() -> tuple[dict, bytes]:
        if rng.random() < 0.03:
            k = int(rng.integers(0, len(corpus["real"])))
            return corpus["real"][k], corpus["real_bin"][k]
        k = int(rng.integers(0, len(corpus["small"])))
        return corpus["small"][k], corpus["small_bin"][k]

    def mutated_ruleset_file() -> bytes:
        """A rule-set file's bytes: a mutated binary or a mutated JSON tree, even odds."""
        rs, blob = pick_ruleset()
        if rng.random() < 0.5:
            return mutate_binary(blob, rng)
        return to_text(mutate_tree(rs, rng)).encode()

    for i in range(n):
        r = rng.random()
        if r < 0.30:  # a mutated envelope, in memory, to every dict loader
            rs, _ = pick_ruleset()
            d = mutate_tree(rs, rng)
            g = np.random.default_rng(0)
            fz.call("ruleset_from_dict", ruleset_from_dict, d, g)
            fz.call("architectures.from_dict", from_dict, d, g)
            if isinstance(d, dict) and isinstance(d.get("modules"), dict) and d["modules"]:
                body = next(iter(d["modules"].values()))
                if isinstance(body, dict):
                    body = {k: v for k, v in body.items() if k != "kind"}
                for cls in (ClassifierSystem, XCSClassifierSystem):
                    fz.call(f"{cls.__name__}.from_dict", cls.from_dict, body, g)
            got = fz.call("load_ruleset(dict)", load_ruleset, d)
            if got is not None:
                fz.call("pack_ruleset", pack_ruleset, got)
        elif r < 0.36:  # a module of the right kind, mutated, to its own loader
            rs, _ = pick_ruleset()
            name = str(rng.choice(list(rs["modules"])))
            body = {k: v for k, v in rs["modules"][name].items() if k != "kind"}
            cls = (
                ClassifierSystem
                if rs["modules"][name].get("kind", "strength") == "strength"
                else (XCSClassifierSystem)
            )
            fz.call(
                f"{cls.__name__}.from_dict",
                cls.from_dict,
                mutate_tree(body, rng),
                np.random.default_rng(1),
            )
        elif r < 0.56:  # a mutated binary, as bytes and as a file, through export
            _, blob = pick_ruleset()
            data = mutate_binary(blob, rng)
            fz.call("unpack_ruleset", unpack_ruleset, data)
            rs_path.write_bytes(data)
            fmt = str(rng.choice(["json", "bin", "c"]))
            fz.call(
                "export_ruleset(bin)",
                export_ruleset,
                str(rs_path),
                fmt,
                str(out / f"x.{ {'json': 'json', 'bin': 'bin', 'c': 'h'}[fmt] }"),
            )
        elif r < 0.72:  # mutated JSON text in a file: load, export, and hil's check
            rs, _ = pick_ruleset()
            if rng.random() < 0.5:
                text = to_text(mutate_tree(rs, rng)).encode()
            else:
                text = mutate_bytes(json.dumps(rs).encode(), rng, TOKENS)
            rs_path.write_bytes(text)
            got = fz.call("load_ruleset(json file)", load_ruleset, rs_path)
            fz.call("export_ruleset(json)", export_ruleset, str(rs_path), None, str(out / "x.bin"))
            if got is not None:
                preset = str(rng.choice(["light-circle", "heat-light", "three-switch"]))
                fz.call(
                    "hil check_ruleset_fits",
                    check_ruleset_fits,
                    got,
                    preset,
                    force=bool(rng.integers(0, 2)),
                )
        elif r < 0.78:  # random bytes to every file loader
            data = rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
            if rng.random() < 0.5:
                data = b"ANRS" + data
            fz.call("unpack_ruleset", unpack_ruleset, data)
            rs_path.write_bytes(data)
            fz.call("load_ruleset(random file)", load_ruleset, rs_path)
            csv_path = src / "random.csv"
            csv_path.write_bytes(data)
            fz.call("read_episode(random)", read_episode, csv_path)
        elif r < 0.93:  # a mutated episode.csv (and sometimes metrics.json), read back
            csv_bytes, metrics = corpus["episodes"][int(rng.integers(0, 2))]
            data = mutate_bytes(csv_bytes, rng, CSV_TOKENS)
            if rng.random() < 0.05:
                data = data.replace(b"\n", b"," + b"1" * 200_000 + b"\n", 1)
            (run_dir / "episode.csv").write_bytes(data)
            if rng.random() < 0.1:
                m = json.loads(metrics)
                metrics = to_text(
                    mutate_tree(
                        {"seed": m["seed"], "preset": m["preset"], "config": m["config"]}, rng
                    )
                ).encode()
            (run_dir / "metrics.json").write_bytes(metrics)
            fz.call("read_episode", read_episode, run_dir / "episode.csv")
            if i % 100 == 0:  # the whole replay (it builds the world and records)
                fz.call("replay", replay, run_dir, out / "replay.rrd")
        else:  # the CLI itself: export, hil --ruleset, replay and view, in-process
            k = int(rng.integers(0, 4))
            if k == 0:
                rs_path.write_bytes(mutated_ruleset_file())
                target = str(rng.choice([str(out / "c.h"), str(out / "c.json"), str(out)]))
                argv = ["export", str(rs_path), "-o", target]
                if rng.random() < 0.5:
                    argv += ["--format", str(rng.choice(["json", "bin", "c"]))]
                fz.cli("animat export", argv)
            elif k == 1:
                rs_path.write_bytes(mutated_ruleset_file())
                argv = [
                    "hil",
                    str(rng.choice(["light-circle", "heat-light"])),
                    "--ruleset",
                    str(rs_path),
                    "-q",
                    "--out",
                    str(out / "hil"),
                ]
                if rng.random() < 0.3:
                    argv.append("--force")
                fz.cli("animat hil --ruleset", argv)
            elif k == 2:
                csv_bytes, metrics = corpus["episodes"][int(rng.integers(0, 2))]
                (run_dir / "episode.csv").write_bytes(mutate_bytes(csv_bytes, rng, CSV_TOKENS))
                (run_dir / "metrics.json").write_bytes(metrics)
                if i % 10 == 0:
                    fz.cli("animat replay", ["replay", str(run_dir), "-o", str(out / "r.rrd")])
                else:
                    fz.call("read_episode", read_episode, run_dir / "episode.csv")
            else:
                good_rrd = corpus["rrd"]
                data = good_rrd if rng.random() < 0.3 else mutate_bytes(good_rrd, rng, TOKENS)
                rrd.write_bytes(data[:20_000] if rng.random() < 0.5 else data)
                argv = ["view", str(rng.choice([str(rrd), str(src), str(src / "none.rrd")]))]
                if rng.random() < 0.7:
                    argv.append("--web")
                for opt, vals in (
                    ("--port", ["0", "9090", "70000", "-1", "x"]),
                    ("--grpc-port", ["9090", "0", "65536", "1.5"]),
                    (
                        "--bind",
                        ["127.0.0.1", "::1", "0.0.0.0", "nohost", "1.2.3", "", "127.0.0.1\x00"],
                    ),
                ):
                    if rng.random() < 0.4:
                        argv += [opt, str(rng.choice(vals))]
                fz.cli("animat view", argv)
    return fz


def report(fz: Fuzz, n: int, wall: float) -> str:
    per = ", ".join(f"{k} {v}" for k, v in sorted(fz.counts.items()))
    return f"{n} inputs in {wall:.1f} s ({sum(fz.counts.values())} loader calls: {per})"


def test_the_issue_triggers_are_refused_with_value_errors(tmp_path):
    """The valid-CRC triggers of issue 11: each a ValueError, never another exception."""
    rs = real_rulesets()[1]  # heat-light: hierarchical
    cases = {
        "inputs Infinity": (
            "layout",
            lambda d: d["layout"]["modules"][0].update(inputs=[["light", float("inf")]]),
        ),
        "excitation_levels 5": (
            "excitation_levels",
            lambda d: d["layout"]["params"].update(excitation_levels=5),
        ),
        "excitation_levels []": (
            "excitation_levels",
            lambda d: d["layout"]["params"].update(excitation_levels=[]),
        ),
        "metadata 50,000 deep": ("nest", lambda d: d.update(note=deep(50_000))),
        "a fourth coordinator": ("coordinator", lambda d: d["layout"].update(coordinator="x")),
        "an unknown parameter": ("params", lambda d: d["layout"]["params"].update(speed=1)),
    }
    for _name, (word, edit) in cases.items():
        d = json.loads(json.dumps(rs))
        edit(d)
        for loader in (ruleset_from_dict, from_dict):
            with pytest.raises(ValueError, match=word):
                loader(d, np.random.default_rng(0))
        with pytest.raises(ValueError, match=word):
            load_ruleset(d)
    # the same as a binary with a valid CRC: refused by the node's checks (invalid_ruleset)
    blob = bytearray(pack_ruleset(rs))
    meta_size = struct.unpack_from("<I", blob, 36)[0]
    meta = json.loads(blob[len(blob) - meta_size :])
    for edit in (
        lambda m: m["extra"]["layout"]["params"].update(excitation_levels=5),
        lambda m: m["extra"]["layout"]["modules"][0].update(inputs=[["light", 1e999]]),
    ):
        m = json.loads(json.dumps(meta))
        edit(m)
        new = json.dumps(m).replace("Infinity", "1e999").encode()
        b = bytearray(blob[: len(blob) - meta_size] + new)
        struct.pack_into("<I", b, 36, len(new))
        with pytest.raises(ValueError) as err:
            unpack_ruleset(fix_binary(b, _always()))
        assert err.value.reason == "invalid_ruleset"
    b = bytearray(blob[: len(blob) - meta_size] + b'{"configs":' + b"[" * 50_000)
    struct.pack_into("<I", b, 36, len(b) - (len(blob) - meta_size))
    with pytest.raises(ValueError, match="metadata") as err:
        unpack_ruleset(fix_binary(b, _always()))
    assert err.value.reason == "invalid_ruleset"
    path = tmp_path / "deep.json"
    path.write_text('{"format": "animat-ruleset", "x": ' + "[" * 50_000 + "]" * 50_000 + "}")
    with pytest.raises(ValueError, match="nests too deep"):
        load_ruleset(path)


def _always():
    """A generator whose ``random()`` is always 0: ``fix_binary`` then always fixes."""

    class G:
        def random(self):
            return 0.0

    return G()


def test_excitation_levels_of_the_wrong_length_never_reach_a_decision():
    """``excitation_levels: []`` used to pass every loader and fail at the first decision."""
    rs = json.loads(json.dumps(small_rulesets()[4]))  # hierarchical, strength modules
    assert rs["architecture"] == "hierarchical"
    for levels in ([], [0.5] * 3, [0.5] * 5, ["a"] * 4, [2, 0, 0, 0], [float("nan")] * 4):
        rs["layout"]["params"]["excitation_levels"] = levels
        with pytest.raises(ValueError, match="excitation_levels"):
            from_dict(rs, np.random.default_rng(0))


def test_loaders_raise_only_documented_errors(corpus, tmp_path, monkeypatch):
    """The CI size: a few thousand loader calls, every loader reached."""
    t = time.perf_counter()
    n = 600
    fz = run_fuzz(corpus, n, seed=11, tmp=tmp_path, monkeypatch=monkeypatch)
    wall = time.perf_counter() - t
    assert not fz.failures, "\n".join(fz.failures[:20])
    for target in (
        "ruleset_from_dict",
        "architectures.from_dict",
        "ClassifierSystem.from_dict",
        "XCSClassifierSystem.from_dict",
        "load_ruleset(json file)",
        "unpack_ruleset",
        "export_ruleset(bin)",
        "export_ruleset(json)",
        "hil check_ruleset_fits",
        "read_episode",
        "animat export",
        "animat hil --ruleset",
        "animat view",
    ):
        assert fz.counts.get(target, 0) > 0, (target, report(fz, n, wall))
    print(report(fz, n, wall))


@pytest.mark.slow
def test_loaders_raise_only_documented_errors_full_size(corpus, tmp_path, monkeypatch):
    """The issue's target: 250,000 fuzzed inputs, 0 undocumented exceptions."""
    t = time.perf_counter()
    n = 250_000
    fz = run_fuzz(corpus, n, seed=2026, tmp=tmp_path, monkeypatch=monkeypatch)
    wall = time.perf_counter() - t
    print(report(fz, n, wall))
    assert not fz.failures, f"{len(fz.failures)} failures:\n" + "\n".join(fz.failures[:30])


if __name__ == "__main__":  # pragma: no cover - a quick look: python tests/test_loader_fuzz.py N
    import sys

    os.environ.setdefault("MUJOCO_GL", "disable")
    sys.exit(pytest.main([__file__, "-q", "-p", "no:cacheprovider", "-s"]))
