"""The complete model (controllers/tinbergen.py): activation, inhibition, release,
motivation, the parents' signals, the move, rule sets, and the three-tinbergen preset."""

import json

import numpy as np
import pytest

from animat.presets import parse_centers, resolve
from animat.runner import resolve_config, run_episode
from controllers import LCSConfig, ModuleSpec, XCSConfig
from controllers import architectures as A
from controllers.tinbergen import Tinbergen, centers_from_params
from robot.config import ConfigError
from robot.sim import SimRobot

N, E, S, STAY = 0b0001, 0b0101, 0b1001, 0b0000
THREE = [
    ModuleSpec("light", (("light", 4),), "light"),
    ModuleSpec("food", (("food", 4),), "food"),
    ModuleSpec("predator", (("predator", 4),), "predator"),
]
CENTERS = [
    {"name": "survive", "children": ["predator", "light"]},
    {"name": "forage", "children": ["food", "light"]},
    {"name": "drive", "children": ["survive", "forage"]},
]


class Fixed:
    """A stand-in learner: always answers ``action``; records its messages."""

    def __init__(self, action, weight=1.0):
        self.action, self.w, self.calls, self.paid = action, weight, [], []

    def step(self, msgs):
        self.calls.append(list(msgs))
        return self.action

    def weight(self):
        return self.w

    def reward(self, payoff, *, executed=True):
        self.paid.append((payoff, executed))


def build(centers=CENTERS, specs=THREE, **params):
    cfg = LCSConfig(population_size=40)
    return A.build("tinbergen", specs, cfg, np.random.default_rng(0),
                   params={"centers": centers, **params})  # fmt: skip


def fix(arch, **actions):
    """Replace learners by stand-ins answering the given actions."""
    out = {}
    for name, action in actions.items():
        out[name] = arch.learners[name] = Fixed(action)
    return out


def msgs(light=0, food=0, predator=0, **more):
    return {"light": light, "food": food, "predator": predator, **more}


def test_centers_are_read_with_levels_parents_and_receptive_fields():
    arch = build()
    assert [(c.name, c.level) for c in arch.centers] == [("survive", 2), ("forage", 2),
                                                          ("drive", 3)]  # fmt: skip
    assert arch.parents["light"] == [("survive", 1), ("forage", 1)]  # two parents
    assert arch.field["survive"] == ["light", "predator"]  # leaf order
    assert arch.field["drive"] == ["light", "food", "predator"]
    # a higher center's learner reads its field's stimulus bits, answers 2 bits per child
    assert arch.learners["drive"].config.condition_bits == 3
    assert arch.learners["survive"].config.action_bits == 4
    names = [d["name"] for d in arch.describe_centers()]
    assert names == ["light", "food", "predator", "survive", "forage", "drive"]


@pytest.mark.parametrize(
    "centers, message",
    [
        ({"name": "x"}, "a list of centers"),
        ([{"name": "x", "children": ["light"]}], "2 to 8"),
        ([{"name": "x", "children": ["light", "nope"]}], "not leaves or centers"),
        ([{"name": "drive", "children": ["survive", "light"]},
          {"name": "survive", "children": ["predator", "food"]}], "listed before it"),
        ([{"name": "light", "children": ["food", "predator"]}], "used twice"),
        ([{"name": "x", "children": ["food", "food"]}], "twice"),
    ],
)  # fmt: skip
def test_bad_centers_are_refused_naming_the_problem(centers, message):
    with pytest.raises(ValueError, match=message):
        centers_from_params(centers, ["light", "food", "predator"])


def test_a_lone_stimulus_releases_its_leaf_and_its_proposal_is_the_move():
    arch = build()
    f = fix(arch, light=E, food=N, predator=S, survive=0, forage=0, drive=0)
    d = arch.decide(msgs(light=0b0100))
    assert d.motor == E and d.in_control == "light"
    assert arch.activation["light"] == pytest.approx(1.0)  # stimulus_gain * 1
    assert arch.released == {"light": True, "food": False, "predator": False,
                             "survive": True, "forage": True, "drive": True}  # fmt: skip
    # no center has two stimulated leaves below it: none steps, no leaf but light proposes
    assert not f["drive"].calls and not f["survive"].calls and not f["food"].calls
    assert d.acted == ("light",)


def test_parents_signals_excite_and_inhibit_their_children():
    arch = build(parent_gain=1.0)
    # survive answers 11 for predator (+1) and 00 for light (-1); drive answers 11 11
    fix(arch, light=E, food=N, predator=S, survive=0b1100, forage=0b1010, drive=0b1111)
    d = arch.decide(msgs(light=0b0100, predator=0b1000))
    # drive's field: light, food, predator stimuli -> 101
    assert arch.learners["drive"].calls == [[0b101]]
    assert arch.learners["survive"].calls == [[0b11]]  # light, predator
    assert arch.excitation_in["survive"] == pytest.approx(1.0)
    assert arch.excitation_in["predator"] == pytest.approx(1.0)
    assert arch.excitation_in["light"] == pytest.approx(-1.0)  # forage has one stimulus
    assert not arch.learners["forage"].calls
    assert arch.activation["predator"] == pytest.approx(2.0)
    assert arch.activation["light"] == pytest.approx(0.0)
    assert not arch.released["light"] and d.motor == S and d.in_control == "predator"
    assert d.overruled == ("light",)  # it proposed (and learns), it did not act
    assert set(d.acted) == {"light", "predator", "drive", "survive"}
    # a center proposes its subtree's move, judged by the first active of its behaviours
    assert d.proposals["survive"].motor == S and d.proposals["drive"].motor == S
    assert d.proposals["survive"].behaviour == "light|predator"
    assert d.proposals["drive"].behaviour == "light|food|predator"


def test_inhibition_comes_from_last_cycles_released_neighbours():
    arch = build(inhibition=0.5, parent_gain=0.0)
    fix(arch, light=E, food=N, predator=S, survive=0, forage=0, drive=0)
    m = msgs(light=0b0100, predator=0b1000)
    arch.decide(m)
    assert arch.activation["light"] == pytest.approx(1.0)  # nobody was released before
    assert arch.activation["predator"] == pytest.approx(1.0)
    d = arch.decide(m)  # both were released: each inhibits the other by 0.5 * 1.0
    assert arch.inhibition_in["light"] == pytest.approx(0.5)
    assert arch.activation["predator"] == pytest.approx(0.5)
    # equal weights, opposite... here E and S: the weighted average of the two proposals
    assert d.motor != STAY and set(arch.released[n] for n in ("light", "predator")) == {True}


def test_settled_competition_inhibits_within_the_cycle():
    """settle = T: from A = E, T rounds of A = E - inhibition * sum max(A, 0) over the level's
    other stimulated centers. A stimulus that has just appeared inhibits its rival on its
    first cycle (with settle 0 only the previous cycle's released centers inhibit)."""
    m = msgs(light=0b0100, predator=0b1000)
    arch = build(inhibition=0.5, parent_gain=0.0, motivation_gain=0.0, settle=1)
    fix(arch, light=E, food=N, predator=S, survive=0, forage=0, drive=0)
    arch.decide(m)  # first cycle: each inhibits the other by 0.5 * E = 0.5 at once
    assert arch.inhibition_in["light"] == 0.5 and arch.activation["predator"] == 0.5
    arch = build(inhibition=0.5, parent_gain=1.0, settle=2)
    # survive answers 11 for predator (+1), 00 for light (-1): E light 0, E predator 2
    fix(arch, light=E, food=N, predator=S, survive=0b1100, forage=0b1010, drive=0b1111)
    arch.decide(m)
    # round 1: light 0 - 0.5 * 2 = -1, predator 2 - 0.5 * 0 = 2;
    # round 2: light 0 - 0.5 * 2 = -1, predator 2 - 0.5 * max(-1, 0) = 2
    assert arch.activation["light"] == -1.0 and arch.activation["predator"] == 2.0
    assert arch.inhibition_in["light"] == 1.0 and arch.inhibition_in["predator"] == 0.0
    # food has no stimulus: its motivation excites it (E 1), light inhibits it (to 0.5), it
    # inhibits nobody (light keeps 1) and is not released
    arch = build(inhibition=0.5, parent_gain=0.0, settle=3, motivations={"food": ["hunger", 2]})
    fix(arch, light=E, food=N, predator=S, survive=0, forage=0, drive=0)
    arch.decide(msgs(light=0b0100, hunger=3))
    assert arch.activation["light"] == 1.0 and arch.activation["food"] == 0.5
    assert not arch.released["food"]


def test_settle_rounds_follow_the_equations_and_the_default_is_the_previous_cycle():
    arch = build(inhibition=0.4, parent_gain=0.0, settle=5)
    fix(arch, light=E, food=N, predator=S, survive=0, forage=0, drive=0)
    m = msgs(light=0b0100, food=0b0010, predator=0b1000)
    arch.decide(m)
    e = {"light": 1.0, "food": 1.0, "predator": 1.0}
    cur = dict(e)
    for _ in range(5):
        cur = {n: e[n] - 0.4 * sum(max(cur[o], 0.0) for o in e if o != n) for n in e}
    assert {n: arch.activation[n] for n in e} == cur
    assert build().settle == 0 and build().params["settle"] == 0
    for bad in (-1, 1.5, 21, "2", True):
        with pytest.raises(ValueError, match="settle"):
            build(settle=bad)
    with pytest.raises(ConfigError, match="arch.settle"):
        resolve_config("three-tinbergen", ["arch.settle=21"])
    assert resolve_config("three-tinbergen", ["arch.settle=4"]).arch.settle == 4


def test_release_threshold_with_hysteresis():
    specs = [ModuleSpec("light", (("light", 4),), "light"),
             ModuleSpec("food", (("food", 4),), "food")]  # fmt: skip

    def motivated(**params):  # the food center's activation: its motivation alone
        return build(centers=[{"name": "root", "children": ["light", "food"]}], specs=specs,
                     motivations={"food": ["hunger", 2]}, stimulus_gain=0.0, inhibition=0.0,
                     **params)  # fmt: skip

    arch = motivated(release_threshold=0.5, release_hysteresis=0.25)
    fix(arch, light=E, food=N, root=0b1111)
    arch.parent_gain = 0.0  # activation = the food center's motivation alone
    seq = [(3, True), (1, True), (0, False), (1, False), (2, True)]  # hunger level, released
    for level, released in seq:
        arch.decide({"light": 0b0100, "food": 0b0001, "hunger": level})
        assert arch.activation["food"] == pytest.approx(level / 3)
        assert arch.released["food"] is released, (level, arch.activation["food"])
    off = motivated(release_threshold=0.0, parent_gain=0.0)
    fix(off, light=E, food=N, root=0)
    for level, released in [(1, True), (0, False)]:  # releasing off: released when A > 0
        off.decide({"light": 0b0100, "food": 0b0001, "hunger": level})
        assert off.released["food"] is released


def test_a_missing_motivation_message_is_a_clear_error():
    arch = build(motivations={"food": ["hunger", 2]})
    with pytest.raises(ValueError, match="hunger"):
        arch.decide(msgs(light=0b0100))


def test_black_box_payoff_reaches_overruled_leaves_as_not_executed():
    arch = build()
    f = fix(arch, light=E, food=N, predator=S, survive=0b1100, forage=0, drive=0b1111)
    arch.decide(msgs(light=0b0100, predator=0b1000))
    arch.reward(1.0)
    assert f["predator"].paid == [(1.0, True)]
    assert f["light"].paid == [(1.0, False)]
    assert f["survive"].paid == [(1.0, True)] and not f["forage"].paid


@pytest.mark.parametrize("kind", [LCSConfig(population_size=40), XCSConfig(population_size=40)])
def test_rule_set_round_trip_loads_what_was_saved_and_loads_the_same_twice(kind):
    params = {"centers": CENTERS, "motivations": {"food": ["hunger", 2]}}
    arch = A.build("tinbergen", THREE, kind, np.random.default_rng(3), params=params)
    rng = np.random.default_rng(9)
    stream = [{"light": int(rng.integers(1, 16)), "food": int(rng.integers(0, 16)),
               "predator": int(rng.integers(0, 16)) * int(rng.integers(0, 2)),
               "hunger": int(rng.integers(0, 4))} for _ in range(300)]  # fmt: skip
    for m in stream[:200]:
        arch.decide(m)
        arch.reward(float(rng.choice([1.0, -0.5])))
    saved = json.loads(json.dumps(arch.to_dict()))
    assert json.loads(json.dumps(A.from_dict(saved, np.random.default_rng(1)).to_dict())) == saved
    assert saved["architecture"] == "tinbergen"
    assert set(saved["modules"]) == {"light", "food", "predator", "survive", "forage", "drive"}
    copy = A.from_dict(saved, np.random.default_rng(5))
    arch2 = A.from_dict(saved, np.random.default_rng(5))
    a = [copy.decide(m).motor for m in stream[200:]]
    b = [arch2.decide(m).motor for m in stream[200:]]
    assert a == b
    assert isinstance(copy, Tinbergen) and copy.params["centers"] == CENTERS


def test_a_rule_set_missing_a_center_learner_is_refused():
    saved = build().to_dict()
    del saved["modules"]["forage"]
    with pytest.raises(ValueError, match="forage"):
        A.from_dict(saved, np.random.default_rng(0))
    saved = build().to_dict()
    saved["layout"]["params"]["parent_levels"] = [0, 0, 0, 2]
    with pytest.raises(ValueError, match="parent_levels"):
        A.from_dict(saved, np.random.default_rng(0))


def test_telemetry_reports_activation_release_and_inhibition():
    arch = build()
    arch.decide(msgs(light=0b0100, predator=0b1000))
    tel = arch.telemetry()
    for name in ("light", "predator", "survive", "drive"):
        assert {"activation", "released", "excitation_in", "inhibition_in"} <= set(tel[name])
    assert tel["light"]["stimulus"] and not tel["food"]["stimulus"]


def test_config_keys_and_errors():
    cfg = resolve_config("three-tinbergen")
    assert cfg.arch.name == "tinbergen" and cfg.sensors.hunger_bits == 2
    assert parse_centers("a:x,y;b:a,z") == [{"name": "a", "children": ["x", "y"]},
                                            {"name": "b", "children": ["a", "z"]}]  # fmt: skip
    with pytest.raises(ConfigError, match="NAME:CHILD"):
        resolve_config("three-tinbergen", ["arch.centers=survive:predator"])
    with pytest.raises(ConfigError, match="hunger_bits"):
        resolve_config("three-tinbergen", ["sensors.hunger_bits=0", "arch.motivations=food:hunger"])
    with pytest.raises(ConfigError, match="arch.centers.*nope"):
        resolve_config("three-tinbergen", ["arch.centers=x:light,nope"])
    assert (
        resolve(  # the releasing mechanisms off
            __import__("animat.presets", fromlist=["get_preset"]).get_preset("three-tinbergen"),
            ["arch.release_threshold=0"],
        ).arch.release_threshold
        == 0
    )


def test_the_robot_publishes_its_hunger_level_when_asked():
    cfg = resolve_config("three-tinbergen")
    with SimRobot(cfg, seed=0) as robot:
        obs = robot.observe()
        assert obs.widths["hunger"] == 2
        assert obs.messages["hunger"] == min(3, int(robot.hunger * 4))
    with SimRobot(resolve_config("three-switch"), seed=0) as robot:
        assert "hunger" not in robot.observe().messages


def test_three_tinbergen_runs_and_reports_centers_and_switches(tmp_path):
    given = ["arch.centers=default"]
    res = run_episode("three-tinbergen", cycles=400, seed=1, out_dir=str(tmp_path),
                      overrides=given)  # fmt: skip
    m = res.metrics
    levels = {c["name"]: (c["level"], c["parents"]) for c in m["centers"]}
    assert levels["light"] == (1, ["survive", "forage"]) and levels["drive"] == (3, [])
    assert m["switches_per_100"] >= 0 and m["performance"] is not None
    saved = json.loads((tmp_path / "ruleset.json").read_text())
    assert saved["architecture"] == "tinbergen"
    again = run_episode("three-tinbergen", cycles=400, seed=1, overrides=given)
    assert again.metrics["performance"] == m["performance"]  # deterministic
    assert again.metrics["switches_per_100"] == m["switches_per_100"]


def test_the_recording_shows_every_centers_activation_release_and_inhibition(tmp_path):
    from test_recording import read_rrd, scalars

    from animat.recording import Recorder

    rec = Recorder(tmp_path / "t.rrd", name="three-tinbergen", chunk=50)
    seen = []

    class Watch:
        def on_start(self, info):
            self.ctrl = info.controller

        def on_cycle(self, record):
            seen.append({n: (self.ctrl.activation[n], self.ctrl.released[n])
                         for n in self.ctrl.names})  # fmt: skip

        def close(self):
            pass

        def metrics(self):
            return {}

    run_episode("three-tinbergen", cycles=120, seed=2, progress=False, hooks=[rec, Watch()],
                overrides=["arch.centers=default"])  # fmt: skip
    rrd = read_rrd(tmp_path / "t.rrd")
    for name in ("light", "food", "predator", "survive", "forage", "drive"):
        for key in ("activation", "released", "inhibition_in", "excitation_in"):
            assert f"/lcs/{name}/{key}" in rrd, (name, key)
        assert np.allclose(scalars(rrd[f"/lcs/{name}/activation"]), [s[name][0] for s in seen])
        assert np.array_equal(scalars(rrd[f"/lcs/{name}/released"]),
                              [float(s[name][1]) for s in seen])  # fmt: skip


def test_association_creates_a_common_center_for_centers_released_together():
    specs = THREE[:2]
    arch = A.build("tinbergen", specs, LCSConfig(population_size=40), np.random.default_rng(0),
                   params={"centers": [], "associate": 50, "associate_threshold": 0.2})  # fmt: skip
    assert arch.centers == ()
    for _ in range(49):
        arch.decide(msgs(light=0b0100, food=0b0001))  # both stimulated, both released
        assert arch.centers == ()  # the window is not full yet
    arch.decide(msgs(light=0b0100, food=0b0001))
    (c,) = arch.centers
    assert (c.name, c.children, c.level) == ("light+food", ("light", "food"), 2)
    assert arch.created_at["light+food"] == 50
    assert arch.learners["light+food"].config.condition_bits == 2
    arch.decide(msgs(light=0b0100, food=0b0001))
    assert arch.learners["light+food"].to_dict()  # it stepped: a released center, a conflict
    for _ in range(200):  # the pair has a common ancestor now: nothing more is created
        arch.decide(msgs(light=0b0100, food=0b0001))
    assert len(arch.centers) == 1
    saved = json.loads(json.dumps(arch.to_dict()))
    loaded = A.from_dict(saved, np.random.default_rng(1))
    assert [c.name for c in loaded.centers] == ["light+food"] and loaded.growth is None


def test_association_needs_the_threshold_of_the_window():
    specs = THREE[:2]
    arch = A.build("tinbergen", specs, LCSConfig(population_size=40), np.random.default_rng(0),
                   params={"centers": [], "associate": 50, "associate_threshold": 0.5})  # fmt: skip
    for t in range(300):  # together on 2 cycles of 5: 40 % < 50 %
        arch.decide(msgs(light=0b0100, food=0b0001 if t % 5 < 2 else 0))
    assert arch.centers == ()


def test_extendibility_grows_a_leaf_and_a_center_when_a_new_stimulus_appears():
    specs = THREE[:2]
    cand = THREE[2].to_dict()
    params = {"centers": [{"name": "forage", "children": ["food", "light"]}],
              "candidates": [cand]}  # fmt: skip
    arch = A.build("tinbergen", specs, LCSConfig(population_size=40), np.random.default_rng(0),
                   params=params)  # fmt: skip
    old = dict(arch.learners)
    for _ in range(30):
        arch.decide(msgs(light=0b0100, food=0b0001))
    assert "predator" not in arch.learners
    d = arch.decide(msgs(light=0b0100, food=0b0001, predator=0b0010))
    assert "predator" in d.proposals  # it proposes on the very cycle its stimulus appears
    assert arch.created_at["predator"] == 31 and arch.created_at["light+food+preda"] == 31
    new = arch._center["light+food+preda"]
    assert new.children == ("forage", "predator") and new.level == 3
    assert all(arch.learners[n] is lr for n, lr in old.items())  # the others are kept
    assert arch.candidates == [] and arch.params["candidates"] == []
    names = [c["name"] for c in arch.describe_centers()]
    assert names == ["light", "food", "predator", "forage", "light+food+preda"]


def test_a_late_predator_waits_outside_and_enters_at_its_cycle():
    cfg = resolve_config("novel-tinbergen", ["predator.appear_at=5"])
    with SimRobot(cfg, seed=0) as robot:
        assert robot.get_position("predator") == (100.0, 100.0)
        for _ in range(4):
            robot.step(0)
            assert robot.get_position("predator") == (100.0, 100.0)
            assert robot.observe().messages["predator"] == 0
        robot.step(0)
        assert robot.get_position("predator") == (cfg.predator.x, cfg.predator.y)


def test_novel_tinbergen_grows_its_predator_center_and_reports_before_and_after():
    late = ["predator.appear_at=300", "predator.x=0.4", "predator.y=0.4"]
    res = run_episode("novel-tinbergen", cycles=900, seed=0, overrides=late)
    m = res.metrics
    grown = {c["name"]: c["created_at"] for c in m["centers"]}
    assert m["novel"]["first_cycle"] == 301
    assert grown["predator"] == grown["light+food+preda"] == m["novel"]["first_sensed"]
    assert set(m["novel"]["before"]) == {"predator", "food", "light"}
    assert m["novel"]["before"]["predator"] is None
    assert m["novel"]["after"] == m["behaviours"]


def test_three_tinbergen_grows_its_centers_by_association():
    m = run_episode("three-tinbergen", cycles=3000, seed=1002).metrics
    grown = [c for c in m["centers"] if c["created_at"]]
    assert grown and all(c["level"] >= 2 for c in grown)
    assert all(0 < c["created_at"] <= 3000 for c in grown)
    assert m["config"]["arch"]["centers"] == "none"


@pytest.mark.parametrize("centers", [[], CENTERS])
def test_a_tinbergen_rule_set_packs_to_the_binary_and_back(centers):
    """The binary carries a complete-model rule set with its architecture code, 4 (the C
    runtime runs it too: tests/test_firmware_tinbergen.py), with or without centers above
    the leaves."""
    from sim2real.packing import ARCH_CODES, pack_ruleset, runtime_block, unpack_ruleset

    arch = build(centers=centers, motivations={"food": ["hunger", 2]})
    for _ in range(30):
        arch.decide(msgs(light=0b0100, food=0b0001, predator=0b1000, hunger=3))
        arch.reward(1.0)
    rs = json.loads(json.dumps(arch.to_dict()))
    assert runtime_block(rs)[4] == ARCH_CODES["tinbergen"] == 4
    back = unpack_ruleset(pack_ruleset(rs))
    again = A.from_dict(back, np.random.default_rng(0))
    assert isinstance(again, Tinbergen) and [c.name for c in again.centers] == [
        c["name"] for c in centers
    ]


def test_review_cases_are_refused_with_the_reason():
    with pytest.raises(ValueError, match="candidates.*name a center"):
        build(centers=[{"name": "predator", "children": ["light", "food"]}], specs=THREE[:2],
              candidates=[THREE[2].to_dict()])  # fmt: skip
    with pytest.raises(ValueError, match="release_hysteresis"):
        build(release_threshold=0.5, release_hysteresis=5)
    build(release_threshold=0.0, release_hysteresis=5)  # releasing off: no hysteresis
    with pytest.raises(ValueError, match="parent_levels"):
        build(parent_levels="0000")
    with pytest.raises(ValueError, match="unknown key"):
        build(excitation_levels=[0, 0.3, 0.6, 1])
    with pytest.raises(ConfigError, match="release_hysteresis"):
        resolve_config("three-tinbergen", ["arch.release_hysteresis=2"])
    with pytest.raises(ConfigError, match="every module"):
        resolve_config("three-tinbergen", ["arch.unknown=light,food,predator"])
    with pytest.raises(ConfigError, match="arch.unknown"):
        resolve_config("novel-tinbergen", ["arch.unknown=food", "arch.motivations=food:hunger"])


def test_centers_over_the_two_lights_are_judged_by_the_lights_behaviour():
    m = run_episode("two-lights-vectorial", cycles=600, seed=0,
                    overrides=["arch.name=tinbergen"]).metrics  # fmt: skip
    assert 0 < m["modules"]["drive"] < 1  # judged: right on some cycles, wrong on others


def test_a_rule_set_that_reads_hunger_does_not_fit_a_robot_without_it(tmp_path):
    from animat.rulesets import check_ruleset_fits

    res = run_episode("three-tinbergen", cycles=50, seed=0)
    check_ruleset_fits(res.ruleset, "three-tinbergen")
    for sets in (["sensors.hunger_bits=0", "arch.motivations=none"], ["sensors.hunger_bits=3"]):
        with pytest.raises(ConfigError, match="hunger"):
            check_ruleset_fits(res.ruleset, "three-tinbergen", sets)


def test_novel_after_counts_only_the_window_after_the_predator_came():
    late = ["predator.appear_at=700", "predator.x=0.4", "predator.y=0.4"]
    res = run_episode("novel-tinbergen", cycles=800, seed=0, overrides=late)
    m = res.metrics
    assert m["eval_window"] == [641, 800]  # it starts before the predator comes
    for b, perf in m["novel"]["after"].items():  # cycles 701-800 only
        sel = [t for t in range(700, 800) if res.behaviour[t] == b]
        want = round(float(np.mean(res.correct[sel])), 6) if sel else None
        assert perf == want, (b, perf, want)
    assert m["novel"]["after"]["predator"] is not None  # the predator came near the robot
    short = run_episode("novel-tinbergen", cycles=300, seed=0, overrides=late).metrics
    assert short["novel"] == {"stimulus": "predator", "first_cycle": None}


def test_a_grown_centers_name_fits_a_binary_module_name():
    """Leaves joined by ``+`` while that fits 16 characters (the rule-set binary's module
    names), else each leaf's name cut to the longest prefix that fits; taken names get a
    ``'`` while it fits, and ``centerN`` when nothing fits."""
    from controllers.tinbergen import NAME_MAX

    arch = Tinbergen.__new__(Tinbergen)
    arch.level = {"light": 1, "food": 1, "predator": 1, "light+food": 2}
    arch.candidates = [ModuleSpec("light'", (("light", 4),), "light")]  # a name to come
    assert arch._name(["light"]) == "light''"  # a split leaf's: not a candidate's name
    assert arch._name(["light", "predator"]) == "light+predator"
    assert arch._name(["light", "food"]) == "light+food'"
    assert arch._name(["light", "food", "predator"]) == "light+food+preda"
    arch.level["light+food+preda"] = 3
    assert arch._name(["light", "food", "predator"]) == "ligh+food+pred"
    many = [f"m{i}" for i in range(9)]
    arch.level.update(dict.fromkeys(many, 1))
    name = arch._name(many)
    assert name == "center1" and len(name) <= NAME_MAX


def test_a_loaded_hierarchy_grows_when_it_goes_on_learning_and_not_when_frozen():
    """Extendibility after loading: a rule set trained before its predator came carries the
    predator as a candidate; run on from it (`run --ruleset`), the predator's center grows
    the cycle its stimulus first reaches the sensors, the loaded learners are kept; frozen,
    the hierarchy stays as loaded."""
    rs = run_episode("novel-tinbergen", cycles=400, seed=0, progress=False).ruleset
    assert [c["name"] for c in rs["layout"]["params"]["candidates"]] == ["predator"]
    late = ["predator.appear_at=50", "predator.x=0.4", "predator.y=0.4"]
    m = run_episode("novel-tinbergen", cycles=600, seed=1, overrides=late, ruleset=rs,
                    progress=False).metrics  # fmt: skip
    grown = {c["name"]: c for c in m["centers"] if c["created_at"]}
    assert set(grown) == {"predator", "light+food+preda"}
    assert grown["predator"]["created_at"] == m["novel"]["first_sensed"] > 50
    assert grown["light+food+preda"]["level"] == 3
    assert m["behaviours"]["predator"] is not None  # the new center took part in the run
    frozen = run_episode("novel-tinbergen", cycles=600, seed=1, overrides=late, ruleset=rs,
                         frozen=True, progress=False)  # fmt: skip
    assert all(c["created_at"] == 0 for c in frozen.metrics["centers"])
    assert [c["name"] for c in frozen.ruleset["layout"]["params"]["candidates"]] == ["predator"]


def test_allow_growth_takes_new_learners_from_the_loaded_ones():
    """A new leaf is sized from the first leaf's config and a new center from the first
    center's (here accuracy leaves under a strength center); the loaded learners stay."""
    specs = THREE[:2]
    params = {"centers": [{"name": "forage", "children": ["food", "light"]}],
              "candidates": [THREE[2].to_dict()]}  # fmt: skip
    arch = A.build("tinbergen", specs, XCSConfig(population_size=60), np.random.default_rng(0),
                   coordinator=LCSConfig(population_size=30), params=params)  # fmt: skip
    loaded = A.from_dict(arch.to_dict(), np.random.default_rng(1))
    old = dict(loaded.learners)
    loaded.decide(msgs(light=0b0100, food=0b0001, predator=0b0010))
    assert "predator" not in loaded.learners  # no growth without allow_growth
    loaded.allow_growth(np.random.default_rng(2))
    loaded.decide(msgs(light=0b0100, food=0b0001, predator=0b0010))
    assert isinstance(loaded.learners["predator"].config, XCSConfig)
    assert loaded.learners["predator"].config.population_size == 60
    top = loaded.learners["light+food+preda"].config
    assert isinstance(top, LCSConfig) and top.population_size == 30
    assert all(loaded.learners[n] is lr for n, lr in old.items())


# ---- extendibility on messages: a leaf's rules do not match a value it has not met ----------


def moved(novelty=20, kind="accuracy", **params):
    """One light leaf and a food leaf under a center, accuracy learners, growth on."""
    cfg = XCSConfig(population_size=200) if kind == "accuracy" else LCSConfig(population_size=40)
    params = {"centers": [{"name": "forage", "children": ["food", "light"]}],
              "motivations": {"light": ["hunger", 2]}, "novelty": novelty, **params}  # fmt: skip
    return A.build("tinbergen", THREE[:2], cfg, np.random.default_rng(0), params=params)


def test_a_leaf_meeting_a_value_its_rules_do_not_match_splits_off_a_new_leaf():
    arch = moved()
    for k in range(40):  # the light only ever north, north-east or north-west
        arch.decide(msgs(light=(0b1000, 0b1100, 0b1001)[k % 3], food=0b0001, hunger=1))
        arch.reward(1.0)
    assert arch.domains == {} and len(arch.specs) == 2
    light = arch.learners["light"]
    d = arch.decide(msgs(light=0b0010, food=0b0001, hunger=1))  # south: never met
    assert "light" in d.proposals  # it answered this cycle (and covered the value)
    assert arch.created_at["light'"] == 41
    assert arch.domains["light"] == (0b1000, 0b1001, 0b1100)
    assert arch.domains["light'"] == tuple(v for v in range(1, 16) if v not in (8, 9, 12))
    assert arch.motivations["light'"] == ("hunger", 2)  # its source's motivation too
    # in its source's place: no new center, the source's parents are its parents
    assert [c.name for c in arch.centers] == ["forage"]
    assert arch.describe_centers()[2] == {
        "name": "light'", "level": 1, "parents": ["forage"], "created_at": 41,
        "split_from": "light", "domain": list(arch.domains["light'"]),
    }  # fmt: skip
    assert arch.describe_centers()[0]["domain"] == [0b1000, 0b1001, 0b1100]
    assert arch.split_from == {"light'": "light"} == arch.params["split_from"]
    learned = arch.learners["forage"]
    forage = fix(arch, forage=0b0011)["forage"]  # 00 to food (-1: inhibits), 11 to light
    d = arch.decide(msgs(light=0b0110, food=0b0001, hunger=1))
    assert forage.calls[-1] == [0b11]  # the light's bit: light' is stimulated
    assert arch.excitation_in["light'"] == arch.excitation_in["light"] == 2.0  # 11: +1 x 2
    assert arch.excitation_in["food"] == -2.0
    assert d.proposals["forage"].behaviour == "light|food"  # its leaves' behaviours
    assert "light" not in d.proposals and {"light'", "food"} <= set(d.proposals)
    arch.learners["forage"] = learned
    population = light.to_dict()["classifiers"]
    for _ in range(20):  # the new values reach the new leaf only; the old ones the old leaf
        d = arch.decide(msgs(light=0b0110, food=0, hunger=1))
        assert set(d.proposals) == {"light'"}
        arch.reward(1.0)
    assert light.to_dict()["classifiers"] == population  # the source is not retrained
    d = arch.decide(msgs(light=0b1100, food=0, hunger=1))
    assert set(d.proposals) == {"light"}
    assert [s.name for s in arch.specs] == ["light", "food", "light'"]
    assert arch.params["domains"]["light'"] == list(arch.domains["light'"])


def test_values_met_before_a_leaf_is_established_are_its_own_and_nothing_splits():
    arch = moved(novelty=1000)
    for k in range(60):
        arch.decide(msgs(light=1 + k % 15, food=0b0001, hunger=0))
        arch.reward(1.0)
    assert arch.domains == {} and len(arch.specs) == 2
    assert arch._known["light"] == set(range(1, 16))
    off = moved(novelty=0)
    for k in range(60):
        off.decide(msgs(light=(0b1000, 0b0010)[k >= 30], food=0b0001, hunger=0))
    assert off.domains == {} and len(off.specs) == 2


class Covering(Fixed):
    """A stand-in learner that covers (its rules do not match) the messages in ``covers``."""

    def __init__(self, action, covers):
        super().__init__(action)
        self.covers, self.n_covered = covers, 0

    def step(self, msgs):
        self.n_covered += msgs[0] in self.covers
        return super().step(msgs)


def test_a_new_value_splits_only_if_the_leaf_covers_it():
    """The trigger is the leaf's own learner: a value it has not met but whose rules match
    it (no covering) becomes its own, and its repertoire settles again from there: what
    it covers within ``novelty`` stimulated cycles of its last new value is learning, not
    novelty; the first value it covers after that splits it."""
    arch = moved(novelty=5)
    arch.learners["light"] = Covering(N, covers={0b0010, 0b0001})
    for _ in range(10):
        arch.decide(msgs(light=0b1000, food=1, hunger=0))
    arch.decide(msgs(light=0b0100, food=1, hunger=0))  # new, matched: its own
    assert arch.domains == {} and arch._known["light"] == {0b1000, 0b0100}
    arch.decide(msgs(light=0b0010, food=1, hunger=0))  # covered, but 1 cycle after a new one
    assert arch.domains == {} and 0b0010 in arch._known["light"]
    for _ in range(5):
        arch.decide(msgs(light=0b1000, food=1, hunger=0))
    arch.decide(msgs(light=0b0001, food=1, hunger=0))  # covered, 6 cycles on: a new leaf
    assert arch.domains["light"] == (0b0010, 0b0100, 0b1000)
    assert arch.created_at["light'"] == 18


def test_a_split_leaf_is_no_child_of_a_center_grown_later():
    """Lone leaves (no centers): the light splits, then a candidate's stimulus appears; the
    new center over the hierarchy's tops takes the light, not the leaf split off it (that
    one stands in the light's place), which is then below it too."""
    params = {"centers": [], "novelty": 5, "candidates": [THREE[2].to_dict()]}
    arch = A.build("tinbergen", THREE[:2], XCSConfig(population_size=200),
                   np.random.default_rng(0), params=params)  # fmt: skip
    arch.learners["light"] = Covering(N, covers={0b0010})
    for _ in range(10):
        arch.decide(msgs(light=0b1000, food=1))
    arch.decide(msgs(light=0b0010, food=1))
    assert arch.split_from == {"light'": "light"} and arch.centers == ()
    for _ in range(5):  # the new leaf's own values: it watches none (it has a domain)
        arch.decide(msgs(light=0b0110, food=1))
    d = arch.decide(msgs(light=0b0110, food=1, predator=0b0001))
    (top,) = arch.centers
    assert top.children == ("light", "food", "predator")
    assert arch._below[top.name] == ["light", "food", "light'", "predator"]
    assert {"light'", "predator"} <= set(d.proposals)
    assert arch.describe_centers()[2]["parents"] == [top.name]  # light''s: the light's
    with pytest.raises(ValueError, match="stand in its place"):
        A.build("tinbergen", [*THREE, ModuleSpec("light'", (("light", 4),), "light")],
                LCSConfig(population_size=20), np.random.default_rng(0),
                params={"centers": [{"name": "c", "children": ["light'", "food"]}],
                        "domains": {"light": [8], "light'": [2]},
                        "split_from": {"light'": "light"}})  # fmt: skip


def test_association_counts_a_split_leaf_as_its_source():
    """Released together with food, the light or the leaf split off it count as one pair,
    (light, food), whichever of the two it is: a center over light and food grows."""
    two = {"light": [8], "light'": [2]}
    twin = [*THREE[:2], ModuleSpec("light'", (("light", 4),), "light")]
    arch = A.build("tinbergen", twin, LCSConfig(population_size=30), np.random.default_rng(0),
                   params={"centers": [], "associate": 10, "associate_threshold": 0.6,
                           "domains": two, "split_from": {"light'": "light"}})  # fmt: skip
    for k in range(10):
        arch.decide(msgs(light=(0b1000, 0b0010)[k % 2], food=1))
    (c,) = arch.centers
    assert c.children == ("light", "food") and arch._below[c.name] == ["light", "food", "light'"]


def test_a_watching_rule_set_carries_the_values_its_leaves_met():
    arch = moved(novelty=50)
    for k in range(30):
        arch.decide(msgs(light=(0b1000, 0b1100)[k % 2], food=0b0001, hunger=0))
        arch.reward(1.0)
    rs = json.loads(json.dumps(arch.to_dict()))
    assert rs["layout"]["params"]["known"] == {"light": [8, 12], "food": [1]}
    loaded = A.from_dict(rs, np.random.default_rng(0))
    assert loaded._known["light"] == {8, 12} and loaded._met["light"] == 0
    assert "known" not in moved(novelty=0).to_dict()["layout"]["params"]
    with pytest.raises(ValueError, match="layout.params.known.light: takes distinct"):
        build(known={"light": [0]})


def test_domains_round_trip_and_bad_domains_are_refused():
    arch = moved()
    for k in range(41):
        arch.decide(msgs(light=(0b1000, 0b1100)[k % 2] if k < 40 else 0b0010, food=1, hunger=1))
        arch.reward(1.0)
    assert "light'" in arch.domains
    again = A.from_dict(json.loads(json.dumps(arch.to_dict())), np.random.default_rng(0))
    assert again.domains == arch.domains and again.growth is None
    assert again.decide(msgs(light=0b0010, food=0, hunger=1)).proposals.keys() == {"light'"}
    for bad, message in (
        ({"sun": [1]}, "not a leaf"),
        ({"light": []}, "distinct stimulus values 1 to 15"),
        ({"light": [0, 3]}, "distinct stimulus values"),
        ({"light": [16]}, "distinct stimulus values"),
        ({"light": [3, 3]}, "distinct stimulus values"),
        ({"light": [True]}, "distinct stimulus values"),
        ([1, 2], "takes {leaf"),
    ):
        with pytest.raises(ValueError, match=message):
            build(specs=THREE, domains=bad)
    two = {"light": [8], "light'": [1, 2]}
    twin = [*THREE, ModuleSpec("light'", (("light", 4),), "light")]
    assert build(specs=twin, domains=two, split_from={"light'": "light"}).split_from == {
        "light'": "light"
    }
    for split, domains, message in (
        ({"light'": "sun"}, two, "takes another leaf"),
        ({"light'": "light'"}, two, "takes another leaf"),
        ({"light'": "food"}, {**two, "food": [4]}, "reads its source's inputs"),
        ({"light'": "light"}, {"light'": [1, 2]}, "disjoint domains"),
        ({"light'": "light"}, {"light": [1, 8], "light'": [1, 2]}, "disjoint domains"),
        ({"light'": "light", "light": "light'"}, two, "was split off a leaf itself"),
        (["light'"], two, "takes {leaf: source leaf}"),
        ({"light'": ["light"]}, two, "takes another leaf"),
    ):
        with pytest.raises(ValueError, match=message):
            build(specs=twin, domains=domains, split_from=split)
    three = [*twin, ModuleSpec("light''", (("light", 4),), "light")]
    with pytest.raises(ValueError, match="a leaf splits once"):
        build(specs=three, domains={**two, "light''": [4]},
              split_from={"light'": "light", "light''": "light"})  # fmt: skip
    with pytest.raises(ValueError, match="novelty: takes whole cycles"):
        build(novelty=2.5)
    wide = [ModuleSpec("light", (("light", 4),), "light"),
            ModuleSpec("us", (("us", 4),), "")]  # fmt: skip
    assert build(centers=[], specs=wide, domains={"us": [1, 2]}).domains == {"us": (1, 2)}


def test_moved_tinbergen_splits_its_light_leaf_after_the_light_moves(tmp_path):
    import csv

    sets = ["light.switch_cycle=400", "arch.novelty=150"]
    res = run_episode("moved-tinbergen", cycles=700, seed=0, overrides=sets, progress=False,
                      out_dir=str(tmp_path))  # fmt: skip
    grown = {c["name"]: c for c in res.metrics["centers"]}
    assert 400 < grown["light'"]["created_at"] <= 700
    assert grown["light'"]["split_from"] == "light" and "split_from" not in grown["light"]
    assert set(grown["light"]["domain"]).isdisjoint(grown["light'"]["domain"])
    # the moved metrics, against episode.csv (a row's messages are those the next cycle sees)
    rows = list(csv.DictReader(open(tmp_path / "episode.csv")))
    seen = ["0000"] + [r["msg_light"] for r in rows[:-1]]
    mv = res.metrics["moved"]
    old = set(seen[:400])
    first = next(k + 1 for k in range(400, 700) if seen[k] not in old)
    assert mv["first_cycle"] == 401 and mv["first_new"] == first
    window = range(560, 700)  # the evaluation window (the last 20 %), after the move
    for key, pick in (("light_new", lambda m: m not in old), ("light_old", lambda m: m in old)):
        ok = [res.correct[k] for k in window if res.behaviour[k] == "light" and pick(seen[k])]
        assert mv[key] == pytest.approx(np.mean(ok), abs=1e-6), key
    assert mv["after"] == res.metrics["behaviours"]
    domains = res.ruleset["layout"]["params"]["domains"]
    assert set(domains["light"]).isdisjoint(domains["light'"])
    assert all(v & 0b1000 for v in domains["light"])  # the light was north until it moved
    assert res.metrics["config"]["lcs"]["kind"] == "accuracy"  # the preset's learner kind
