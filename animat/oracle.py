"""The oracle: a hand-written policy for each preset's task, reading only the messages.

It is a reference policy, not a bound: a learner can beat it (the best message-only policy
on a trajectory is the run's ``ceiling``, in ``metrics.json``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from contract import DIRECTION_VECTORS, half_plane_vector
from controllers import Controller, Decision
from controllers.architectures import nearest_direction


def _unit(v: tuple[float, float]) -> tuple[float, float]:
    n = math.hypot(*v)
    return (v[0] / n, v[1] / n) if n > 0 else (0.0, 0.0)


class OracleController(Controller):
    """A hand-written policy, checked in this order:

    1. a perceived predator: move directly away from it (north when it is sensed on every
       side);
    2. hungry and food perceived: towards the food;
    3. two lights: under the ``nearest`` reading towards the light whose distance code
       says it is nearer (fewer thermometer bits; the ``sum`` move on a tie); under
       ``sum`` along the sum of their unit directions (stay when they cancel);
    4. a perceived heat source with a light: the direction nearest the light's that does
       not point towards the heat;
    5. otherwise towards the light (stay on ``0000``).
    """

    name = "oracle"

    def __init__(self, two_lights: str = "sum"):
        if two_lights not in ("sum", "nearest"):
            raise ValueError(f"two_lights takes sum or nearest, got {two_lights!r}")
        self.nearest = two_lights == "nearest"

    def decide(self, messages: Mapping[str, int]) -> Decision:
        return Decision(self._motor(messages))

    def _motor(self, messages: Mapping[str, int]) -> int:
        pred = messages.get("predator", 0)
        if pred:
            vx, vy = half_plane_vector(pred)
            return nearest_direction(-vx, -vy) if (vx or vy) else 1  # N if surrounded
        food = messages.get("food", 0)
        if food:
            return nearest_direction(*half_plane_vector(food))
        if "light_b" in messages:  # two lights
            if self.nearest:
                da = int(messages.get("light_dist", 0)).bit_count()
                db = int(messages.get("light_b_dist", 0)).bit_count()
                if da != db:
                    near = messages.get("light", 0) if da < db else messages["light_b"]
                    return nearest_direction(*half_plane_vector(near))
            ax, ay = _unit(half_plane_vector(messages.get("light", 0)))
            bx, by = _unit(half_plane_vector(messages["light_b"]))
            return nearest_direction(ax + bx, ay + by, 0.5)
        lx, ly = half_plane_vector(messages.get("light", 0))
        heat = messages.get("heat", 0)
        if heat and (lx or ly):
            hx, hy = half_plane_vector(heat)
            best, best_c = 0, -2.0
            norm = math.hypot(lx, ly)
            for k, (ux, uy) in enumerate(DIRECTION_VECTORS):
                if ux * hx + uy * hy > 1e-9:
                    continue
                c = (ux * lx + uy * ly) / norm
                if c > best_c:
                    best, best_c = (k << 1) | 1, c
            return best
        return nearest_direction(lx, ly)
