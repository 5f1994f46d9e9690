"""Contract tests over everything registered: every preset and world runs, is deterministic,
and every MJCF element is named."""

import json

import mujoco
import pytest

import robot
from animat.presets import PRESETS
from animat.runner import run_episode
from controllers import Controller, Decision
from robot.worlds import WORLDS

OBJECTS = [
    (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
    (mujoco.mjtObj.mjOBJ_GEOM, "ngeom"),
    (mujoco.mjtObj.mjOBJ_SITE, "nsite"),
    (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
    (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
    (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor"),
    (mujoco.mjtObj.mjOBJ_LIGHT, "nlight"),
    (mujoco.mjtObj.mjOBJ_MATERIAL, "nmat"),
    (mujoco.mjtObj.mjOBJ_TEXTURE, "ntex"),
]


@pytest.mark.parametrize("world", list(WORLDS))
def test_every_element_named(world):
    with robot.make(world) as r:
        m = r.model
        for obj, count in OBJECTS:
            for i in range(getattr(m, count)):
                name = mujoco.mj_id2name(m, obj, i)
                if obj == mujoco.mjtObj.mjOBJ_BODY and i == 0:
                    assert name == "world"
                    continue
                assert name, f"{world}: unnamed {obj.name} #{i}"


@pytest.mark.parametrize("model", ["rob1", "rob2"])
def test_models_load_alone(model):
    from models import model_path

    m = mujoco.MjModel.from_xml_path(model_path(model))
    assert m.nsensor == 20 and m.nu == 2
    for obj, count in OBJECTS:
        for i in range(1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0, getattr(m, count)):
            assert mujoco.mj_id2name(m, obj, i)


@pytest.mark.parametrize("world", list(WORLDS))
def test_every_world_deterministic(world):
    def roll(seed):
        with robot.make(world, seed=seed) as r:
            out = []
            for k in range(30):
                obs = r.step((k * 7) % 16)
                out.append(
                    (
                        obs.messages,
                        r.get_position("robot"),
                        tuple(r.get_position(s) for s in r.sources),
                    )
                )
            return out

    assert roll(1) == roll(1)


@pytest.mark.parametrize("preset", list(PRESETS))
@pytest.mark.parametrize("controller", ["random", "oracle", "lcs", "lcs-accuracy", "lcs-mixed"])
def test_every_preset_runs_and_repeats(tmp_path, preset, controller):
    if not controller.startswith("lcs") and PRESETS[preset].config().training.phase1_cycles:
        pytest.skip("two-phase training needs the lcs modules")
    sets = ["training.phase1_cycles=30"] if "two-phase" in preset else []
    if controller == "lcs-accuracy":  # every module and the coordinator are XCS
        sets += ["lcs.kind=accuracy", "coordinator.kind=accuracy"]
    elif controller == "lcs-mixed":  # XCS modules, a strength coordinator
        sets += ["lcs.kind=accuracy"]
    controller = controller.partition("-")[0]
    kw = dict(cycles=60, seed=2, controller=controller, overrides=sets)
    a = run_episode(preset, out_dir=str(tmp_path / "a"), **kw)
    b = run_episode(preset, out_dir=str(tmp_path / "b"), **kw)
    assert (tmp_path / "a/episode.csv").read_bytes() == (tmp_path / "b/episode.csv").read_bytes()
    ma, mb = dict(a.metrics), dict(b.metrics)
    ma.pop("timing"), mb.pop("timing")
    assert ma == mb
    ceiling = a.metrics["ceiling"]
    assert ceiling is not None and 0.0 < ceiling <= 1.0
    if controller == "oracle":  # a fixed message-only policy cannot beat the best one
        assert a.metrics["performance"] <= ceiling + 0.02
    if controller == "lcs":
        assert (tmp_path / "a/ruleset.json").read_bytes() == (
            tmp_path / "b/ruleset.json"
        ).read_bytes()
        rs = json.loads((tmp_path / "a/ruleset.json").read_text())
        kinds = {n: m["kind"] for n, m in rs["modules"].items()}
        from animat.presets import get_preset

        default = get_preset(preset).lcs_kind  # moved-tinbergen's modules: accuracy
        want = "accuracy" if "lcs.kind=accuracy" in sets else default
        coord = rs["layout"]["coordinator"]
        # the coordinator, or the complete model's centers above the modules
        coords = {coord} | {c["name"] for c in rs["layout"]["params"].get("centers", [])}
        assert all(k == want for n, k in kinds.items() if n not in coords), kinds
        cwant = "accuracy" if "coordinator.kind=accuracy" in sets else "strength"
        assert all(kinds[c] == cwant for c in coords if c is not None), kinds


class Boom(Controller):
    """A controller that fails at a given cycle."""

    name = "boom"

    def __init__(self, at, exc):
        self.at, self.exc, self.n = at, exc, 0

    def decide(self, messages):
        self.n += 1
        if self.n == self.at:
            raise self.exc
        return Decision(0b0101)


@pytest.mark.parametrize("exc", [KeyboardInterrupt(), RuntimeError("sensor fell off")])
def test_interrupted_run_keeps_consistent_files(tmp_path, exc):
    import json

    with pytest.raises(type(exc)):
        run_episode("light-circle", cycles=100, controller=Boom(31, exc), out_dir=str(tmp_path))
    rows = (tmp_path / "episode.csv").read_text().splitlines()
    assert len(rows) == 31 and rows[-1].startswith("30,")
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["cycles"] == 30 and m["interrupted"] == type(exc).__name__
