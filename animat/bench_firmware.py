"""What the firmware runtime costs and changes: its decisions per second on the host, the
Cortex-M4 build's flash and RAM for the presets' rule sets, and the onboard semantics
against the simulator's on the same rule sets.

    python -m animat.bench_firmware [--seeds 5] [--repeats 5] [--json FILE] [--quick]

- **Speed:** ``firmware/build/animat_fw_host`` (``make -C firmware host``) and ``animat
  decide``'s Python reference on the same 200,000 lines (100,000 with ``--quick``) for
  light-circle's 300-classifier rule set; medians of the repeats, the lines' parsing
  included.
- **Memory** (where ``arm-none-eabi-gcc`` is installed): ``make -C firmware cortex-m4`` with
  ``AFW_MAX_CLASSIFIERS`` set to the rule set's largest module; flash = the runtime's code
  and constants plus the rule-set image (it stays in flash, read in place), RAM = the
  runtime's state (``afw_runtime``) plus its data.
- **Semantics:** each preset trained on a seed, then run frozen on another seed in the
  simulator twice: with the simulator's controller (numpy's generator, the arctangent) and
  with the onboard one (``sim2real.firmware.onboard_controller``: the deployed numbers, the
  onboard generator, the exact direction rule); performance over the frozen run's
  evaluation window, per seed.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from animat.cliparse import OneLineParser

ROOT = Path(__file__).resolve().parents[1]
FW = ROOT / "firmware"
#: Presets of the semantics comparison: (preset that trains, its architecture in words,
#: preset of the frozen run (the same world), frozen cycles).
SEMANTICS = (
    ("light-circle", "monolithic", "light-circle", 1000),
    ("heat-light", "hierarchical", "heat-light", 3000),
    ("two-lights-vectorial", "vectorial", "two-lights-vectorial", 6000),
    ("three-switch-two-phase", "switch", "three-switch", 6000),
)


def _make(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "-s", "-C", str(FW), *args], capture_output=True, text=True)


def _lines(n: int, seed: int = 0) -> str:
    rng = np.random.default_rng(seed)
    return "".join(
        f"light={int(rng.integers(16)):04b} us=0000 ir=0000 touch={int(rng.integers(16)):04b}\n"
        for _ in range(n)
    )


def speed(blob: bytes, n: int, repeats: int, log) -> dict:
    """Decisions per second of the host program and of the Python reference."""
    proc = _make("host")
    if proc.returncode != 0:
        raise RuntimeError(f"make -C firmware host failed: {proc.stderr.strip()}")
    text = _lines(n)
    out: dict[str, list[float]] = {"firmware host": [], "python reference": []}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "rules.bin")
        Path(path).write_bytes(blob)
        cmds = {
            "firmware host": [str(FW / "build" / "animat_fw_host"), path],
            "python reference": [sys.executable, "-m", "animat", "decide", path],
        }
        answers = {}
        for rep in range(repeats):
            for name, cmd in cmds.items():
                if name == "python reference" and rep >= max(1, repeats // 2):
                    continue  # slow: fewer repeats
                t0 = time.perf_counter()
                p = subprocess.run(cmd, input=text, capture_output=True, text=True)
                wall = time.perf_counter() - t0
                if p.returncode != 0:
                    raise RuntimeError(f"{name}: {p.stderr.strip()}")
                answers[name] = p.stdout
                out[name].append(n / wall)
                log(f"speed repeat {rep + 1}: {name}: {n / wall:,.0f} decisions/s")
    return {
        "lines": n,
        "decisions_per_s": {k: statistics.median(v) for k, v in out.items()},
        "identical_lines": answers["firmware host"] == answers["python reference"],
    }


def memory(rulesets: dict[str, bytes], log) -> dict | None:
    """Flash and RAM of the Cortex-M4 build for each rule set (None without the toolchain)."""
    if shutil.which("arm-none-eabi-gcc") is None:
        log("memory: arm-none-eabi-gcc is not installed (apt-get install gcc-arm-none-eabi "
            "libnewlib-arm-none-eabi); skipped")  # fmt: skip
        return None
    from sim2real.packing import unpack_ruleset

    out = {}
    for name, blob in rulesets.items():
        rs = unpack_ruleset(blob)
        largest = max(len(m["classifiers"]) for m in rs["modules"].values())
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "rules.bin")
            Path(path).write_bytes(blob)
            p = _make("cortex-m4-size", f"IMAGE={path}",
                      f"DEFS=-DAFW_MAX_CLASSIFIERS={max(largest, 1)}")  # fmt: skip
        if p.returncode != 0:
            raise RuntimeError(f"make cortex-m4-size failed: {p.stderr.strip()}")
        sizes = json.loads(p.stdout.strip().splitlines()[-1])
        flash = sizes["text"] + sizes["data"]  # code, constants and the image; .data's copy
        ram = sizes["data"] + sizes["bss"]
        out[name] = {"image_bytes": len(blob), "classifiers_max": largest, **sizes,
                     "flash_bytes": flash, "ram_bytes": ram}  # fmt: skip
        log(f"memory: {name}: flash {flash:,} B (of which the image {len(blob):,}), RAM "
            f"{ram:,} B (the runtime's state {sizes['runtime']:,})")  # fmt: skip
    return out


def semantics(seeds: list[int], log, quick: bool = False) -> dict:
    """Performance of the same frozen rule sets under both semantics, per preset and seed."""
    from animat.presets import get_preset
    from animat.runner import run_episode
    from controllers.architectures import from_dict
    from sim2real.firmware import onboard_controller
    from sim2real.packing import pack_ruleset, unpack_ruleset

    out = {}
    for preset, arch, frozen_preset, frozen_cycles in SEMANTICS:
        cycles = get_preset(preset).cycles // (10 if quick else 1)
        rows = []
        for seed in seeds:
            trained = run_episode(preset, cycles=cycles, seed=seed, progress=False).ruleset
            deployed = unpack_ruleset(pack_ruleset(trained))
            sim = from_dict(trained, np.random.default_rng(seed))
            sim.learning = False
            onboard = onboard_controller(deployed, seed)
            perf = {}
            for label, ctrl in (("simulator", sim), ("onboard", onboard)):
                m = run_episode(frozen_preset, cycles=frozen_cycles, seed=seed + 500,
                                controller=ctrl, progress=False).metrics  # fmt: skip
                perf[label] = m["performance"]
            rows.append({"seed": seed, **perf})
            log(f"semantics: {preset} seed {seed}: simulator {perf['simulator']:.3f}, "
                f"onboard {perf['onboard']:.3f}")  # fmt: skip
        diff = [r["onboard"] - r["simulator"] for r in rows]
        out[preset] = {"architecture": arch, "runs": rows,
                       "mean_simulator": statistics.mean(r["simulator"] for r in rows),
                       "mean_onboard": statistics.mean(r["onboard"] for r in rows),
                       "mean_difference": statistics.mean(diff)}  # fmt: skip
    return out


def main(argv=None) -> int:
    ap = OneLineParser(prog="python -m animat.bench_firmware", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds of the semantics comparison")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the speed runs")
    ap.add_argument("--json", metavar="FILE", help="write every number here")
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    args = ap.parse_args(argv)
    ap.check_output(args.json)  # before the runs, not after them
    if shutil.which("cc") is None or shutil.which("make") is None:
        print(f"{ap.prog}: error: needs a C compiler and make (apt-get install "
              "build-essential)", file=sys.stderr)  # fmt: skip
        return 2

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    from animat.runner import run_episode
    from sim2real.packing import pack_ruleset

    t0 = time.perf_counter()
    rulesets = {p: pack_ruleset(run_episode(p, seed=0, progress=False).ruleset)
                for p in ("light-circle", "three-switch")}  # fmt: skip
    res = {
        "speed": speed(
            rulesets["light-circle"], 100_000 if args.quick else 200_000, args.repeats, log
        ),  # fmt: skip
        "memory": memory(rulesets, log),
        "semantics": semantics(list(range(1000, 1000 + args.seeds)), log, args.quick),
    }
    res["wall_s"] = time.perf_counter() - t0
    sp = res["speed"]["decisions_per_s"]
    print(
        f"decisions/s: firmware host {sp['firmware host']:,.0f}, Python reference "
        f"{sp['python reference']:,.0f} (identical lines: {res['speed']['identical_lines']})"
    )
    for name, m in (res["memory"] or {}).items():
        print(f"{name}: flash {m['flash_bytes']:,} B, RAM {m['ram_bytes']:,} B "
              f"(image {m['image_bytes']:,} B)")  # fmt: skip
    print("| preset | architecture | simulator | onboard | onboard - simulator |")
    print("| --- | --- | --- | --- | --- |")
    for preset, s in res["semantics"].items():
        print(f"| {preset} | {s['architecture']} | {s['mean_simulator']:.3f} | "
              f"{s['mean_onboard']:.3f} | {s['mean_difference']:+.3f} |")  # fmt: skip
    if args.json:
        from animat.files import write_atomic

        write_atomic(args.json, json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
