"""Build a world's MuJoCo model with ``dm_control.mjcf``: arena, obstacles, robot, sources.

The arena (models/arena.xml) gets its walls resized to ``arena.half_size`` and the
obstacles added; the robot model (rob1, rob2 or a user's MJCF file) is attached under its
model name (element names become ``rob1/...``); every source is a mocap body carrying only
sites (rangefinder rays do not hit sites, so sources never echo). Every element is named.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
from dm_control import mjcf

from models import ModelError, model_path
from robot.worlds import WorldConfig

#: Height (m) of the chassis centre, of the sources, and of every ray.
HEIGHT = 0.08

#: Named elements a robot MJCF must define (without the attachment prefix).
REQUIRED = {
    "joint": ("slide_x", "slide_y"),
    "actuator": ("drive_x", "drive_y"),
    "sensor": tuple(f"us_{s}_{k}" for s in "nesw" for k in range(3))
    + tuple(f"ir_{s}" for s in "nesw")
    + tuple(f"touch_{s}" for s in "nesw"),
    "body": ("chassis",),
}

#: Named elements a differential-drive robot MJCF (``robot.body=diff``) must define.
REQUIRED_DIFF = {
    "joint": ("root", "wheel_left", "wheel_right"),
    "actuator": ("wheel_left", "wheel_right"),
    "geom": ("wheel_left", "wheel_right"),
    "sensor": REQUIRED["sensor"] + ("compass",),
    "body": ("chassis",),
}

#: Collision bit of the floor and of the diff body's wheels and casters (walls, obstacles
#: and chassis use bit 1, so wheels never touch walls and the chassis never the floor).
FLOOR_BIT = 2

COLOURS = {
    "yellow": (1.0, 0.9, 0.1, 1.0),
    "red": (0.95, 0.15, 0.1, 1.0),
    "blue": (0.15, 0.35, 1.0, 1.0),
    "green": (0.1, 0.8, 0.2, 1.0),
    "white": (1.0, 1.0, 1.0, 1.0),
}


@dataclass
class BuiltWorld:
    """The compiled model, its XML and the robot's name prefix."""

    model: mujoco.MjModel
    xml: str
    prefix: str
    model_path: str
    modalities: tuple[str, ...]
    sources: tuple[str, ...]


def prefix_of(robot: mjcf.RootElement) -> str:
    """The name prefix of an attached robot model's elements (``"rob1/"``)."""
    return robot.model + "/"


def _load(path: str) -> mjcf.RootElement:
    try:
        return mjcf.from_path(path)
    except Exception as exc:  # dm_control raises many kinds for a bad file
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"malformed MJCF file {path}: {first}") from None


def _source(root: mjcf.RootElement, name: str, x: float, y: float, rgba, size: float = 0.05):
    body = root.worldbody.add("body", name=name, mocap=True, pos=[x, y, HEIGHT])
    body.add("site", name=f"{name}_marker", type="sphere", size=[size], rgba=list(rgba))
    return body


def build_world(cfg: WorldConfig) -> BuiltWorld:
    """Compose and compile the MuJoCo model of a world config."""
    arena = _load(model_path("arena"))
    h = cfg.arena.half_size
    for name, pos, size in (
        ("wall_n", (0, h + 0.05, 0.1), (h + 0.1, 0.05, 0.1)),
        ("wall_e", (h + 0.05, 0, 0.1), (0.05, h + 0.1, 0.1)),
        ("wall_s", (0, -h - 0.05, 0.1), (h + 0.1, 0.05, 0.1)),
        ("wall_w", (-h - 0.05, 0, 0.1), (0.05, h + 0.1, 0.1)),
    ):
        wall = arena.find("geom", name)
        wall.pos, wall.size = list(pos), list(size)
    arena.find("geom", "floor").size = [h + 1, h + 1, 0.1]
    for i, (x, y, hx, hy) in enumerate(cfg.arena.obstacle_boxes()):
        arena.worldbody.add(
            "geom",
            name=f"obstacle_{i}",
            type="box",
            pos=[x, y, 0.1],
            size=[hx, hy, 0.1],
            material="obstacle",
        )
    arena.option.timestep = cfg.sim.timestep
    # One body tree moves (the robot's; the sources are mocap bodies), so the constraints
    # never form more than one island: MuJoCo's island discovery would be work that
    # changes nothing (the same episode bit for bit, about 6 % less physics time).
    arena.option.flag.island = "disable"

    diff = cfg.robot.body == "diff"
    name = cfg.robot.model
    if diff and name in ("rob1", "rob2", "rob2h"):
        name += "_diff"
    path = model_path(name)
    robot = _load(path)
    required = REQUIRED_DIFF if diff else REQUIRED
    missing = [
        f"{kind} {name}"
        for kind, names in required.items()
        for name in names
        if robot.find(kind, name) is None
    ]
    if missing:
        layout = "chassis_diff.xml" if diff else "chassis.xml"
        raise ModelError(
            f"robot MJCF {path} lacks the named elements {', '.join(missing[:6])}"
            + (" ..." if len(missing) > 6 else "")
            + f" (see models/common/{layout} for the required layout"
            + ("; robot.body=diff needs a differential-drive model)" if diff else ")")
        )
    if diff:
        floor = arena.find("geom", "floor")
        floor.contype = floor.conaffinity = FLOOR_BIT
        # Semi-implicit Euler for this body: implicitfast's implicit velocity-servo term on
        # the light wheels makes the chassis run ahead of the wheel rims while it
        # accelerates (an integration artefact); Euler rolls physically (the rims slip a
        # little behind) and is cheaper. The wheels' armature keeps the servos stable.
        arena.option.integrator = "Euler"
    text = robot.find("text", "modalities")
    modalities = tuple(text.data.split()) if text is not None else ("us", "ir", "touch")
    if diff:
        # MuJoCo allows a free joint only on a top-level body: move the model's free joint
        # onto the attachment frame (the chassis sits at the frame's origin in x, y).
        joint = robot.find("joint", "root")
        joint.remove()
    frame = arena.worldbody.attach(robot)
    frame.pos = [cfg.robot.x, cfg.robot.y, 0.0]
    if diff:
        frame.add("freejoint", name="root")
    prefix = prefix_of(robot)

    sources = []
    if cfg.light.enabled:
        _source(
            arena,
            "light",
            cfg.light.x,
            cfg.light.y,
            COLOURS.get(cfg.light.colour, COLOURS["yellow"]),
        )
        sources.append("light")
    if cfg.light_b.enabled:
        _source(
            arena,
            "light_b",
            cfg.light_b.x,
            cfg.light_b.y,
            COLOURS.get(cfg.light_b.colour, COLOURS["blue"]),
        )
        sources.append("light_b")
    if cfg.heat.enabled:
        body = _source(arena, "heat", cfg.heat.x, cfg.heat.y, (1.0, 0.4, 0.0, 1.0), 0.07)
        body.add(
            "site",
            name="heat_danger",
            type="cylinder",
            size=[cfg.heat.danger_radius, 0.002],
            pos=[0, 0, -HEIGHT + 0.003],
            rgba=[1.0, 0.3, 0.0, 0.25],
        )
        sources.append("heat")
    if cfg.food.enabled:
        _source(arena, "food", cfg.food.x, cfg.food.y, (0.2, 0.8, 0.2, 1.0), 0.06)
        sources.append("food")
    if cfg.predator.enabled:
        _source(arena, "predator", cfg.predator.x, cfg.predator.y, (0.6, 0.0, 0.6, 1.0), 0.09)
        sources.append("predator")

    for kind, needs in (
        ("heat", cfg.heat.enabled),
        ("food", cfg.food.enabled),
        ("predator", cfg.predator.enabled),
    ):
        if needs and kind not in modalities:
            raise ModelError(
                f"the world has a {kind} source but robot model {cfg.robot.model} has no {kind} "
                f"sensors (its modalities: {' '.join(modalities)}); use "
                + ("robot.model=rob1" if kind == "heat" else "robot.model=rob2")
            )

    xml = arena.to_xml_string()
    try:
        model = mujoco.MjModel.from_xml_string(xml, arena.get_assets())
    except ValueError as exc:
        raise ModelError(
            f"MJCF model {path} does not compile: {str(exc).splitlines()[0]}"
        ) from None
    return BuiltWorld(model, xml, prefix, path, modalities, tuple(sources))
