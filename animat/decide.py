"""``animat decide``: a deployed rule set deciding line by line, as the firmware does.

The Python reference of the onboard semantics (:mod:`sim2real.firmware`): given the same
rule set, seed and input lines, it prints the same lines as the firmware's host program
(``make -C firmware host``, then ``firmware/build/animat_fw_host``), frozen or, with
``--learn``, learning from each line's ``r=`` payoff (given after the line's decision). A
JSON rule set is packed and read back first, so that its numbers are the deployed ones
(fixed point, as the firmware sees them).
"""

from __future__ import annotations

import sys
from typing import Any

#: Exit status for a rule set the onboard runtime refuses (as the firmware's host program).
EXIT_IMAGE = 3


def add_decide_parser(sub: Any) -> None:
    """Register ``animat decide`` on the CLI's subparsers."""
    p = sub.add_parser(
        "decide",
        help="run a rule set under the onboard semantics: MODALITY=BITS lines in, motor "
        "messages out (the firmware's reference)",
        description="Reads lines 'MODALITY=BITS ... [r=PAYOFF|r=MODULE:PAYOFF,...]' on stdin "
        "and writes one 4-bit motor message per line, as firmware/build/animat_fw_host does "
        "for the same rule set, seed and lines.",
    )
    p.add_argument("ruleset", metavar="RULESET", help="a rule-set binary (.bin) or ruleset.json")
    p.add_argument("--seed", type=int, default=0, help="the onboard generator's seed (default 0)")
    p.add_argument(
        "--learn",
        action="store_true",
        help="learn onboard from the r= payoffs (either learner kind, as the firmware)",
    )
    p.set_defaults(func=cmd_decide)


def cmd_decide(args: Any) -> int:
    from animat.cli import UserError
    from sim2real.firmware import LineError, UnsupportedOnboard, decide_lines, onboard_controller
    from sim2real.packing import PackError, load_ruleset, pack_ruleset, unpack_ruleset

    if not 0 <= args.seed < 2**64:
        raise UserError(f"--seed takes a whole number in 0 .. 2**64 - 1, got {args.seed}")
    try:
        ruleset = unpack_ruleset(pack_ruleset(load_ruleset(args.ruleset)))
        ctrl = onboard_controller(ruleset, args.seed, learning=args.learn)
    except (PackError, UnsupportedOnboard) as exc:
        reason = getattr(exc, "reason", "unsupported_architecture")
        msg = str(exc) if str(exc).startswith(reason) else f"{reason}: {exc}"
        print(f"animat: error: {args.ruleset}: {msg}", file=sys.stderr)
        return EXIT_IMAGE
    try:
        decide_lines(ctrl, sys.stdin, sys.stdout)
    except LineError as exc:
        raise UserError(str(exc)) from None
    return 0
