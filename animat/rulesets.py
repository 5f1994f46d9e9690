"""Whether a rule set fits a preset: what its modules read against what the preset's robot
sends and its controllers read (``animat run --ruleset`` and ``animat hil --ruleset``)."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

from robot.config import ConfigError


def _inputs_text(inputs: Sequence[Sequence[Any]]) -> str:
    return ", ".join(f"{m} ({b} bits)" for m, b in inputs) or "nothing"


@functools.lru_cache(maxsize=16)
def _robot_widths(cfg: Any) -> dict[str, int]:
    """The messages (modality -> bits) the robot of a resolved config sends."""
    from robot.sim import SimRobot

    with SimRobot(cfg, seed=0) as sim:
        return dict(sim.observe().widths)


def check_ruleset_fits(
    rs: dict[str, Any],
    preset: str,
    overrides: Sequence[str] = (),
    *,
    force: bool = False,
    name: str = "the rule set",
    action: str = "deploy",
    config: Any = None,
) -> None:
    """Refuse to deploy (``animat hil --ruleset``) or run (``animat run --ruleset``) a rule
    set on a preset it was not made for (``config``: the preset's resolved config, instead
    of resolving ``preset`` with ``overrides``).

    A rule set fits when its modules read what the preset's controller of the same
    architecture reads (the modules' names and inputs, from its ``layout`` or older
    ``inputs``) and, when it records what it was made for (``made_for``, written by
    ``animat run``; older rule sets have none), the same world and inputs. ``force``
    deploys a rule set that does not fit anyway, except one that reads a message the
    preset's robot does not send (or sends with another width): that one cannot run.
    A rule set of an architecture the controllers do not know is left to the node, which
    refuses it (``unsupported_architecture``). To run (``action`` ``"run"``), its modules
    must read what the preset's do, even with ``force`` (which then waives only the world).

    Raises:
        ConfigError: Saying what the rule set was made for and what the preset needs.
    """
    import numpy as np

    from animat.presets import module_specs
    from animat.runner import resolve_config, ruleset_made_for
    from controllers import ARCHITECTURES, from_dict

    if rs.get("architecture") not in ARCHITECTURES:
        return
    cfg = resolve_config(preset, overrides) if config is None else config
    ctrl = from_dict(rs, np.random.default_rng(0))
    sends = _robot_widths(cfg)
    reads = [(m, b) for spec in ctrl.modules for m, b in spec.inputs]
    reads += [tuple(mb) for mb in getattr(ctrl, "motivations", {}).values()]  # tinbergen
    absent = [(m, b) for m, b in reads if sends.get(m) != b]
    if absent:
        raise ConfigError(
            f"{name} reads {_inputs_text(absent)}, which {preset}'s robot does not send (it "
            f"sends {_inputs_text(sends.items())}); it cannot run there, not even with --force"
        )
    arch = ctrl.architecture
    want = module_specs(cfg, arch)
    modules = None
    if [(s.name, s.inputs) for s in ctrl.modules] != [(s.name, s.inputs) for s in want]:

        def text(specs):
            return "; ".join(f"{s.name}: {_inputs_text(s.inputs)}" for s in specs)

        modules = (
            f"its {arch} modules read {text(ctrl.modules)}, but {preset}'s {arch} modules "
            f"read {text(want)}"
        )
    if modules is not None and action == "run":
        raise ConfigError(
            f"{name} does not fit {preset}: {modules}; a run's controller reads what the "
            "preset's does (not even --force runs it)"
        )
    if force:
        return
    problems = []
    made = rs.get("made_for")
    here = ruleset_made_for(preset, cfg)
    if isinstance(made, dict):
        if made.get("world") != here["world"]:
            problems.append(
                f"it was made for the world {made.get('world')!r} (preset "
                f"{made.get('preset')!r}), {preset} runs in {here['world']!r}"
            )
        elif made.get("inputs") != here["inputs"]:
            problems.append(
                f"it was made for inputs {made.get('inputs')!r}, {preset}'s are {here['inputs']}"
            )
    if modules is not None:
        problems.append(modules)
    if problems:
        raise ConfigError(
            f"{name} does not fit {preset}: {'; and '.join(problems)}; pass --force to {action} "
            "it anyway"
        )
