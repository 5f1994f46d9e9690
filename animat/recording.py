"""Rerun recordings of episodes: an episode hook that buffers and sends columns, and replay.

One recording (``.rrd``) per episode, like rerun's ``examples/python/template``: its own
recording id (deterministic: derived from preset, seed, controller, cycles and config, so two
runs of the same episode give recordings ``rerun rrd compare`` finds equal), an explicit
``cycle`` sequence timeline and a ``sim_time`` duration timeline (cycle x control period).

Entity layout (every path below is logged; ``<m>`` a modality, ``<s>`` a source, ``<k>`` an
LCS module)::

    world                       static y-up flip for the 2-D top view (north is up)
    world/arena/walls           static: the arena's inner wall faces (line strip)
    world/arena/obstacles       static: obstacle boxes (when the world has any)
    world/robot                 robot pose: the chassis square at its position, per cycle
    world/robot/trail           trajectory so far: one segment per cycle (the top view
                                shows all segments up to the time cursor)
    world/robot/motor           arrow of the commanded move (empty when staying)
    world/sources/<s>           every source (light, light_b by colour, heat, food, predator)
    world/sources/heat/danger   the heat source's danger radius (circle)
    world/rays/us, world/rays/ir           the four sensor rays per side, red on a hit
    world/rays/us/hits, world/rays/ir/hits the hit points
    messages/<m>                each message as a scalar (its int value, MSB first N E S W)
    messages/<m>/bits           ... and as text (its bit string, e.g. "1100")
    motor                       the 4-bit motor message as a scalar
    motor/bits                  ... and as text ("0101 E move")
    task/reward, task/correct   the judgement of every cycle (correct: 1 or 0)
    task/performance            running performance: correct moves among the governed
                                cycles of the last ``window`` cycles
    task/behaviour              the governing behaviour (text, logged when it changes)
    task/distance/<s>           distance from the robot to each source (m)
    lcs/<k>/...                 per learner, when the controller reports telemetry:
                                matched, ga_events, excitation, in_control, acted ...
                                (every number it reports, as scalars), winner (text, when
                                it changes), top_rules (the best rules among those that
                                have acted, a text document logged when the ranking
                                changes), top_values (their strengths or predictions, one
                                series per rank); any other text under its own key
    lcs/<k>/rules               a snapshot of the learner's rules that have acted, every
                                ``snapshot_every`` cycles (a markdown table)

Cost: :meth:`Recorder.on_cycle` only builds one list and appends it (about 3 us a cycle);
every ``chunk`` cycles, and at :meth:`Recorder.close`, the buffer becomes numpy columns
sent with ``RecordingStream.send_columns`` (measured here: one ``rr.log`` per value per
step costs about 300 us a step); ``python -m animat.bench_record`` measures it.

``close`` (called by the runner in a ``finally``, also on Ctrl-C or an exception) sends the
last partial chunk, flushes the stream, writes the rrd footer and renames the temporary
file into place, so an interrupted run leaves a valid recording of every cycle it
completed. A Ctrl-C or SIGTERM while a chunk is being sent, or while the file is finished, is
held back until it is done (:func:`animat.interrupts.deferred`); an episode stopped before
its first cycle leaves no file (:meth:`Recorder.abort`).

:func:`replay` re-creates a recording from a finished run's ``episode.csv`` and
``metrics.json`` (for runs made without recording).
"""

from __future__ import annotations

import contextlib
import json
import os
import uuid
from collections.abc import Callable, Mapping, Sequence
from itertools import chain
from operator import itemgetter
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.components import LineStrip2DBatch
from rerun.encodings import Vec2DBatch

from animat.episode import CycleRecord, EpisodeInfo, Hook
from animat.files import check_writable
from animat.interrupts import deferred
from contract import DIRECTION_VECTORS, N_MOTOR, SIDES, motor_direction, motor_moves, motor_text

#: Rerun application id of every animat recording.
APP_ID = "animat"
#: Cycles buffered before the columns are sent.
CHUNK_CYCLES = 1000
#: Cycles in the running-performance window.
PERFORMANCE_WINDOW = 100
#: Namespace of the deterministic recording ids (uuid5).
ID_NAMESPACE = uuid.UUID("6f1c2a4e-8d3b-5e7f-9a10-2b3c4d5e6f70")

#: Outward unit normals of the faces N, E, S, W (the robot never turns).
NORMALS = np.array([(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)])
#: Unit vectors of the 8 motor directions, clockwise from N (the ``contract``).
MOTOR_VECTORS = np.array(DIRECTION_VECTORS, dtype=float)
MOTOR_TEXT = tuple(motor_text(m) for m in range(N_MOTOR))
#: Cycles between two snapshots of the learners' rules.
SNAPSHOT_CYCLES = 1000
#: Most rules in a snapshot (the best among those that have acted).
SNAPSHOT_RULES = 100

TRAIL = "world/robot/trail"
#: The Arrow type of a line strip (read from a public batch, not rerun's private constant).
_STRIP_TYPE = LineStrip2DBatch([[(0.0, 0.0), (1.0, 1.0)]]).as_arrow_array().type
RAY_MODALITIES = ("us", "ir")
_GREY = (150, 150, 150, 255)
_RAY_OFF = (120, 120, 120, 110)
_RAY_HIT = (235, 60, 50, 255)
_ROBOT = (70, 130, 220, 255)


class _Bits:
    """``bits[value]`` -> the value's bit string of a fixed width (a table up to 12 bits)."""

    def __init__(self, width: int):
        self.fmt = f"0{width}b"
        self.table = [format(v, self.fmt) for v in range(1 << width)] if width <= 12 else None

    def __getitem__(self, value: int) -> str:
        table = self.table
        return table[value] if table is not None else format(int(value), self.fmt)


def recording_id(preset: str, seed: int, controller: str, cycles: int | None, config: Any) -> str:
    """The deterministic recording id of an episode (a UUID string).

    Args:
        preset: the preset name.
        seed: the run's seed.
        controller: the controller's name or spec.
        cycles: the episode length (None when unknown).
        config: the resolved config as a JSON-able dict.
    """
    blob = json.dumps(
        {
            "preset": preset,
            "seed": seed,
            "controller": controller,
            "cycles": cycles,
            "config": config,
        },
        sort_keys=True,
        default=str,
    )
    return str(uuid.uuid5(ID_NAMESPACE, blob))


def default_blueprint(half_size: float, period: float, lcs: bool) -> rrb.Blueprint:
    """The default layout: the 2-D top view beside the time series.

    Args:
        half_size: the arena's half size (m), for the top view's bounds.
        period: the control period (s); playback runs at real time.
        lcs: add the LCS tabs (the controller reports telemetry).
    """
    b = half_size + 0.3
    trail = rrb.VisibleTimeRanges(
        timeline="cycle",
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    top = rrb.Spatial2DView(
        name="top view (north up)",
        origin="/",
        contents=["world/**"],
        visual_bounds=rrb.VisualBounds2D(x_range=[-b, b], y_range=[-b, b]),
        overrides={TRAIL: trail},
    )
    lower: list[rrb.View] = [
        rrb.TimeSeriesView(name="messages", origin="messages"),
        rrb.TimeSeriesView(name="motor", origin="motor"),
    ]
    if lcs:
        lower = [
            rrb.TimeSeriesView(name="LCS", origin="lcs"),
            rrb.TextDocumentView(name="top rules", origin="lcs"),
            *lower,
        ]
    lower.append(rrb.TextLogView(name="log", origin="/"))
    series = rrb.Vertical(
        rrb.TimeSeriesView(name="task", origin="task"),
        rrb.Tabs(*lower),
        row_shares=[1, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(top, series, column_shares=[3, 2]),
        rrb.TimePanel(timeline="cycle", fps=1.0 / period),
        collapse_panels=False,
    )


class Recorder(Hook):
    """An episode hook that records the episode to one ``.rrd`` file.

    Pass it in ``run_episode(..., hooks=[Recorder(path, ...)])``. The file is written to a
    temporary name and renamed into place by :meth:`close`.

    Args:
        path: the ``.rrd`` file to write (its folder is created).
        name: the preset name (recording name and id).
        cycles: the episode length, for the recording id (None: not part of the id).
        controller: the controller spec, for the recording id (default: the controller's
            ``name``).
        chunk: cycles buffered before the columns are sent.
        window: cycles in the running-performance window.
        rec_id: an explicit recording id (default: :func:`recording_id`).
        telemetry: record the controller's ``telemetry()`` every cycle when it reports
            any (its cost is the controller's: it is called once a cycle). It must return
            new objects every call: they are kept until their chunk is sent.
        snapshot_every: log a snapshot of the learners' rules every this many cycles
            (0: never).

    Raises:
        ValueError: when ``path`` does not end in ``.rrd`` or cannot be written (a folder, a
            path below a file, a folder that takes no files), ``chunk`` is not a whole
            number >= 1 or ``snapshot_every`` not one >= 0.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        name: str = "episode",
        cycles: int | None = None,
        controller: str | None = None,
        chunk: int = CHUNK_CYCLES,
        window: int = PERFORMANCE_WINDOW,
        rec_id: str | None = None,
        telemetry: bool = True,
        snapshot_every: int = SNAPSHOT_CYCLES,
    ):
        path = os.fspath(path)
        if not path.endswith(".rrd"):
            raise ValueError(f"a recording is a .rrd file, got {path!r} (e.g. --record run.rrd)")
        check_writable(path, "name a .rrd file in a folder that takes files (e.g. run.rrd)")
        for what, v, least in (("chunk", chunk, 1), ("snapshot_every", snapshot_every, 0)):
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ValueError(f"{what} must be a whole number >= {least}, got {v!r}")
        self.path = path
        self.name = name
        self.cycles = cycles
        self.controller_spec = controller
        self.chunk = chunk
        self.window = int(window)
        self.rec_id = rec_id
        self.record_telemetry = bool(telemetry)
        self.snapshot_every = int(snapshot_every)
        self.rec: rr.RecordingStream | None = None
        self.rows = 0
        self._closed = False
        self._controller: Any = None

    # -- the hook interface ------------------------------------------------------------------

    def on_start(self, info: EpisodeInfo) -> None:
        """Open the recording and log the static scene (arena, sizes, colours, layout)."""
        from robot.config import to_dict

        ctrl = info.controller
        telemetry = ctrl.telemetry if self.record_telemetry and ctrl.reports_telemetry else None
        self._controller = ctrl if ctrl.reports_telemetry else None
        self.start(
            info.robot,
            info.cfg,
            seed=info.seed,
            controller=self.controller_spec or ctrl.name,
            config=to_dict(info.cfg),
            telemetry=telemetry,
        )

    def on_cycle(self, record: CycleRecord) -> None:
        """Buffer one cycle; when ``chunk`` cycles are buffered, first send them as columns.

        The cycle enters the buffer in one ``list.append`` at the very end, so a Ctrl-C
        anywhere in here leaves either all of the cycle or none of it.
        """
        j, scene, obs = record.judgement, record.scene, record.obs
        row = [*scene.robot_after, record.decision.motor, j.correct, j.reward]
        after = scene.sources_after
        for s in self.sources:
            row += after[s]
        raw = obs.raw
        for m in self.ray_names:
            row += raw.get(m) or self._no_hit[m]  # a body may not have reported them yet
        try:
            row += self._msg_get(obs.messages)
        except KeyError:
            row += tuple(obs.messages.get(m, 0) for m in self.message_names)
        tel = self._telemetry() if self._telemetry is not None else None
        if (
            self.snapshot_every
            and self._controller is not None
            and record.cycle % self.snapshot_every == 0
        ):
            snap = (record.cycle, self._controller.rule_tables())
        else:
            snap = None
        if len(self._buf) >= self.chunk:
            self.flush()
        if snap is not None:
            self._snapshots.append(snap)
        self._buf.append((record.cycle, j.behaviour, tel, row))

    def close(self) -> None:
        """Send what is buffered, flush the stream, finish the file. Safe to call twice.

        Ctrl-C and SIGTERM wait until the file is in place, and until the stream's last
        reference is gone (its ``__del__`` flushes again: an interrupt raised in there would
        be swallowed).
        """
        if self._closed or self.rec is None:
            self._closed = True
            return
        self._closed = True
        with deferred():
            rec = self.rec
            try:
                self.flush()
            finally:
                self.rec = None
                rec.flush()
                rec.disconnect()
                del rec
                os.replace(self._tmp, self.path)

    def abort(self) -> None:
        """The episode stopped before its first cycle: close the stream, leave no file."""
        if self._closed:
            return
        self._closed = True
        with deferred():
            rec, self.rec = self.rec, None
            try:
                if rec is not None:
                    rec.disconnect()
                del rec
            finally:
                with contextlib.suppress(OSError, AttributeError):
                    os.remove(self._tmp)

    def outputs(self) -> list[str]:
        """The recording, once :meth:`close` has put it in place."""
        return [self.path] if self._closed and os.path.isfile(self.path) else []

    # -- building blocks (also used by replay) -----------------------------------------------

    def start(
        self,
        robot: Any,
        cfg: Any,
        seed: int,
        controller: str,
        config: dict[str, Any],
        telemetry: Callable[[], Mapping[str, Mapping[str, Any]]] | None = None,
        message_names: Sequence[str] | None = None,
        widths: Mapping[str, int] | None = None,
    ) -> None:
        """Open the stream for ``robot``'s world and log everything static.

        Args:
            robot: a :class:`robot.SimRobot` of the episode's world.
            cfg: the world/run config.
            seed: the run's seed.
            controller: the controller's name or spec.
            config: the config as a dict (recorded and part of the id).
            telemetry: a callable returning the controller's per-module telemetry.
            message_names: the message modalities in order (default: the robot's).
            widths: bits per message (default: the robot's).
        """
        if self.rec is not None:
            raise RuntimeError("this Recorder has already started; use one per episode")
        obs = robot.observe()
        self.message_names = list(message_names if message_names is not None else obs.messages)
        self.widths = dict(widths if widths is not None else obs.widths)
        self.sources = tuple(robot.sources)
        self.period = float(robot.control_period)
        self.ray_names = [m for m in RAY_MODALITIES if m in obs.raw]
        self._msg_get = _getter(self.message_names)
        self._telemetry = telemetry
        self._start_xy = robot.robot_position()
        self._geometry(robot, cfg)
        self._width = 5 + 2 * len(self.sources) + 4 * len(self.ray_names) + len(self.message_names)
        self._reset_buffers()
        self._prev_xy = self._start_xy
        self._last_text: dict[str, str] = {}
        self._last_code: dict[str, int] = {}
        self._last_ranking: dict[str, tuple] = {}
        self._bits = {m: _Bits(self.widths.get(m, 4)) for m in self.message_names}
        self._perf_tail = np.zeros((0, 2), dtype=bool)  # (correct, governed) of recent cycles
        self._series_done: set[str] = set()

        # Signals wait while the stream opens (rerun makes and drops a blueprint stream in
        # there, whose __del__ would swallow an interrupt).
        with deferred():
            rid = self.rec_id or recording_id(self.name, seed, controller, self.cycles, config)
            self.rec_id = rid
            rec = rr.RecordingStream(APP_ID, recording_id=rid)
            folder = os.path.dirname(os.path.abspath(self.path))
            os.makedirs(folder, exist_ok=True)
            self._tmp = f"{self.path}.tmp{os.getpid()}"
            blueprint = default_blueprint(self.half_size, self.period, telemetry is not None)
            try:
                rec.save(self._tmp, default_blueprint=blueprint)
            except RuntimeError as exc:  # rerun's error for a file it cannot create
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else "unknown error"
                raise ValueError(f"cannot write the recording {self.path} ({first})") from None
            self.rec = rec
            rec.send_recording_name(f"{self.name} seed {seed} ({controller})")
            rec.send_property(
                "run",
                rr.AnyValues(
                    preset=self.name,
                    seed=seed,
                    controller=controller,
                    cycles=-1 if self.cycles is None else self.cycles,
                    control_period_s=self.period,
                    config=json.dumps(config, sort_keys=True),
                ),
            )
            self._log_static()

    def add(
        self,
        cycle: int,
        robot_xy: tuple[float, float],
        sources_xy: Sequence[tuple[float, float]],
        rays: Sequence[Sequence[float]],
        messages: Mapping[str, int],
        motor: int,
        judged: tuple[bool, float, str],
        telemetry: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> None:
        """Buffer one cycle from explicit values (what :meth:`on_cycle` reads from the robot).

        Args:
            cycle: the cycle number (1-based).
            robot_xy: the robot's position at the end of the cycle.
            sources_xy: every source's position, in ``robot.sources`` order.
            rays: per ray modality (``us``, ``ir`` where present) the 4 raw ranges N E S W.
            messages: the messages by modality.
            motor: the motor message.
            judged: (correct, reward, governing behaviour).
            telemetry: per-module telemetry (when the controller reports it).
        """
        if len(sources_xy) != len(self.sources) or len(rays) != len(self.ray_names):
            raise ValueError(
                f"add() takes {len(self.sources)} source positions and "
                f"{len(self.ray_names)} ray readings, got {len(sources_xy)} and {len(rays)}"
            )
        row = [robot_xy[0], robot_xy[1], motor, judged[0], judged[1]]
        for p in sources_xy:
            row += tuple(p)[:2]
        for r in rays:
            row += tuple(r)[:4]
        row += self._msg_get(messages)
        tel = dict(telemetry) if telemetry is not None else None
        if len(self._buf) >= self.chunk:
            self.flush()
        self._buf.append((cycle, judged[2], tel, row))

    def flush(self) -> None:
        """Send the buffered cycles as columns (one ``send_columns`` call per entity).

        A Ctrl-C or SIGTERM meanwhile is held back until the chunk is sent, so no chunk is
        half sent.
        """
        if self.rec is None or not self._buf:
            return
        with deferred():
            buf = self._buf
            self._buf = []
            n = len(buf)
            cyc = np.fromiter((b[0] for b in buf), dtype=np.int64, count=n)
            beh = [b[1] for b in buf]
            tel = [b[2] or {} for b in buf] if any(b[2] is not None for b in buf) else []
            flat = np.array(list(chain.from_iterable(b[3] for b in buf)), dtype=np.float64)
            self._send(cyc, flat.reshape(n, self._width), beh, tel)
            self.rows += n

    # -- internals ---------------------------------------------------------------------------

    def _reset_buffers(self) -> None:
        # Per cycle (cycle, behaviour, telemetry or None, row); a row is x, y, motor,
        # correct, reward, then (x, y) per source, 4 ranges per ray modality and one value
        # per message.
        self._buf: list[tuple[int, str, dict | None, list]] = []
        self._snapshots: list[tuple[int, dict[str, list[dict[str, Any]]]]] = []

    def _geometry(self, robot: Any, cfg: Any) -> None:
        model, prefix = robot.model, robot.prefix
        self.half_size = float(cfg.arena.half_size)
        self.obstacles = list(cfg.arena.obstacle_boxes())
        try:
            self.chassis = tuple(float(v) for v in model.geom(prefix + "chassis_box").size[:2])
        except KeyError:
            self.chassis = (0.1, 0.1)
        self.ray_origin: dict[str, np.ndarray] = {}
        self.ray_range: dict[str, float] = {}
        for m, site in (("us", "us_{}_1"), ("ir", "ir_{}")):
            self.ray_origin[m] = np.array(
                [model.site(prefix + site.format(s)).pos[:2] for s in SIDES], dtype=float
            )
        self.ray_range = {"us": float(cfg.sensors.us_range), "ir": float(cfg.sensors.ir_range)}
        self._no_hit = {m: (r,) * 4 for m, r in self.ray_range.items()}
        self.source_style: dict[str, tuple[tuple[int, ...], float]] = {}
        for s in self.sources:
            try:
                site = model.site(f"{s}_marker")
                rgba = tuple(int(round(255 * float(c))) for c in site.rgba)
                size = float(site.size[0])
            except KeyError:
                rgba, size = (255, 255, 255, 255), 0.05
            self.source_style[s] = (rgba, size)
        self.danger = float(cfg.heat.danger_radius) if "heat" in self.sources else None

    def _log_static(self) -> None:
        rec = self.rec
        h = self.half_size
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        square = [[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]]
        rec.log("world/arena/walls", rr.LineStrips2D([square], colors=[_GREY]), static=True)
        if self.obstacles:
            rec.log(
                "world/arena/obstacles",
                rr.Boxes2D(
                    centers=[(x, y) for x, y, _, _ in self.obstacles],
                    half_sizes=[(hx, hy) for _, _, hx, hy in self.obstacles],
                    colors=[_GREY],
                    labels=[f"obstacle {i}" for i in range(len(self.obstacles))],
                ),
                static=True,
            )
        rec.log(
            "world/robot",
            rr.Boxes2D.from_fields(half_sizes=[self.chassis], colors=[_ROBOT], labels=["robot"]),
            static=True,
        )
        rec.log(TRAIL, rr.LineStrips2D.from_fields(colors=[_ROBOT], radii=[0.006]), static=True)
        rec.log(
            "world/robot/motor", rr.Arrows2D.from_fields(colors=[(255, 255, 255, 255)]), static=True
        )
        for s in self.sources:
            rgba, size = self.source_style[s]
            rec.log(
                f"world/sources/{s}",
                rr.Points2D.from_fields(radii=[size], colors=[rgba], labels=[s]),
                static=True,
            )
        if self.danger is not None:
            rec.log(
                "world/sources/heat/danger",
                rr.Ellipses2D.from_fields(
                    half_sizes=[(self.danger, self.danger)],
                    colors=[(255, 80, 0, 200)],
                    labels=[f"danger {self.danger:g} m"],
                ),
                static=True,
            )
        for m in self.ray_names:
            rec.log(
                f"world/rays/{m}/hits",
                rr.Points2D.from_fields(radii=[0.02], colors=[_RAY_HIT]),
                static=True,
            )
        step = rr.SeriesLines(interpolation_mode="StepAfter")
        for m in self.message_names:
            rec.log(f"messages/{m}", step, static=True)
        rec.log("motor", step, static=True)
        rec.log("task/correct", rr.SeriesPoints(marker_sizes=[1.5]), static=True)
        rec.log(
            "task/performance",
            rr.SeriesLines(names=[f"performance (last {self.window} cycles)"]),
            static=True,
        )

    def _send(self, cyc: np.ndarray, table: np.ndarray, beh: list[str], tel: list) -> None:
        rec = self.rec
        n = len(cyc)
        idx = [
            rr.TimeColumn("cycle", sequence=cyc),
            rr.TimeColumn("sim_time", duration=cyc * self.period),
        ]
        send = rec.send_columns
        xy = table[:, :2]
        motor = table[:, 2].astype(np.int64)
        correct = table[:, 3].astype(bool)
        reward = np.ascontiguousarray(table[:, 4])
        col = 5

        # World: robot, trail, commanded move.
        send("world/robot", idx, rr.Boxes2D.columns(centers=xy))
        prev = np.vstack([np.asarray(self._prev_xy, dtype=float)[None], xy[:-1]])
        self._prev_xy = tuple(xy[-1])
        send(TRAIL, idx, rr.LineStrips2D.columns(strips=_segments(np.stack([prev, xy], axis=1))))
        moving = motor_moves(motor).astype(bool)
        vec = MOTOR_VECTORS[motor_direction(motor)] * (0.6 * self.chassis[0] + 0.1)
        lengths = moving.astype(np.int64)
        send(
            "world/robot/motor",
            idx,
            rr.Arrows2D.columns(origins=xy[moving], vectors=vec[moving]).partition(lengths),
        )

        # Sources and their distances.
        for s in self.sources:
            p = np.ascontiguousarray(table[:, col : col + 2])
            col += 2
            send(f"world/sources/{s}", idx, rr.Points2D.columns(positions=p))
            dist = np.hypot(p[:, 0] - xy[:, 0], p[:, 1] - xy[:, 1])
            send(f"task/distance/{s}", idx, rr.Scalars.columns(scalars=dist))
            if s == "heat" and self.danger is not None:
                send("world/sources/heat/danger", idx, rr.Ellipses2D.columns(centers=p))

        # Sensor rays: from each face's ray site along its normal, as long as the reading.
        for m in self.ray_names:
            r = table[:, col : col + 4]  # (n, 4): N E S W
            col += 4
            start = xy[:, None, :] + self.ray_origin[m][None, :, :]
            end = start + r[:, :, None] * NORMALS[None, :, :]
            hit = r < self.ray_range[m] - 1e-9
            colours = np.where(hit[:, :, None], _RAY_HIT, _RAY_OFF).reshape(-1, 4)
            strips = np.stack([start, end], axis=2).reshape(-1, 2, 2)
            send(
                f"world/rays/{m}",
                idx,
                rr.LineStrips2D.columns(
                    strips=_segments(strips), colors=colours.astype(np.uint8)
                ).partition(np.full(n, 4)),
            )
            send(
                f"world/rays/{m}/hits",
                idx,
                rr.Points2D.columns(positions=end[hit]).partition(hit.sum(axis=1)),
            )

        # Messages: scalars and bit strings.
        for m in self.message_names:
            v = table[:, col].astype(np.int64)
            col += 1
            send(f"messages/{m}", idx, rr.Scalars.columns(scalars=v.astype(np.float64)))
            self._send_code_changes(f"messages/{m}/bits", cyc, v, self._bits[m])
        send("motor", idx, rr.Scalars.columns(scalars=motor.astype(np.float64)))
        self._send_code_changes("motor/bits", cyc, motor, MOTOR_TEXT)

        # Task: reward, correct, running performance, governing behaviour.
        send("task/reward", idx, rr.Scalars.columns(scalars=reward))
        send("task/correct", idx, rr.Scalars.columns(scalars=correct.astype(np.float64)))
        governed = np.array([bool(b) for b in beh], dtype=bool)
        send(
            "task/performance",
            idx,
            rr.Scalars.columns(scalars=self._performance(correct, governed)),
        )
        self._send_changes("task/behaviour", cyc, [b or "(none)" for b in beh], rr.TextLog)

        if tel:
            self._send_telemetry(cyc, idx, tel)
        if self._snapshots:
            self._send_snapshots()

    def _send_snapshots(self) -> None:
        """The buffered rule snapshots, one markdown table per learner and snapshot."""
        snaps, self._snapshots = self._snapshots, []
        by_path: dict[str, tuple[list[int], list[str]]] = {}
        for cycle, tables in snaps:
            for name, rows in tables.items():
                cycles, texts = by_path.setdefault(f"lcs/{name}/rules", ([], []))
                cycles.append(cycle)
                texts.append(rule_snapshot(name, cycle, rows))
        for path, (cycles, texts) in by_path.items():
            c = np.asarray(cycles, dtype=np.int64)
            self.rec.send_columns(
                path,
                self._index(c),
                rr.TextDocument.columns(text=texts, media_type="text/markdown"),
            )

    def _performance(self, correct: np.ndarray, governed: np.ndarray) -> np.ndarray:
        """Running performance: correct / governed cycles over the last ``window`` cycles."""
        w = self.window
        tail = self._perf_tail
        c = np.concatenate([tail[:, 0], correct & governed]).astype(np.int64)
        g = np.concatenate([tail[:, 1], governed]).astype(np.int64)
        cc = np.concatenate([[0], np.cumsum(c)])
        cg = np.concatenate([[0], np.cumsum(g)])
        k = len(tail)
        end = np.arange(k + 1, len(c) + 1)
        start = np.maximum(0, end - w)
        num = cc[end] - cc[start]
        den = cg[end] - cg[start]
        with np.errstate(invalid="ignore", divide="ignore"):
            perf = np.where(den > 0, num / np.maximum(den, 1), np.nan)
        keep = min(w, len(c))
        self._perf_tail = np.stack([c[-keep:].astype(bool), g[-keep:].astype(bool)], axis=1)
        return perf.astype(np.float64)

    def _send_code_changes(
        self, path: str, cyc: np.ndarray, codes: np.ndarray, texts: Sequence[str] | _Bits
    ) -> None:
        """Send ``texts[code]`` where the integer code differs from the previous cycle's."""
        change = np.empty(len(codes), dtype=bool)
        change[0] = codes[0] != self._last_code.get(path, -1)
        change[1:] = codes[1:] != codes[:-1]
        self._last_code[path] = int(codes[-1])
        if not change.any():
            return
        c = cyc[change]
        idx = [
            rr.TimeColumn("cycle", sequence=c),
            rr.TimeColumn("sim_time", duration=c * self.period),
        ]
        self.rec.send_columns(path, idx, rr.TextLog.columns(text=[texts[k] for k in codes[change]]))

    def _send_changes(self, path: str, cyc: np.ndarray, texts: Sequence[str], archetype) -> None:
        """Send the texts only where they differ from the previous cycle's."""
        last = self._last_text.get(path)
        keep = []
        for i, t in enumerate(texts):
            if t != last:
                keep.append(i)
                last = t
        self._last_text[path] = last
        if not keep:
            return
        sel = np.asarray(keep)
        c = cyc[sel]
        idx = [
            rr.TimeColumn("cycle", sequence=c),
            rr.TimeColumn("sim_time", duration=c * self.period),
        ]
        self.rec.send_columns(path, idx, archetype.columns(text=[texts[i] for i in keep]))

    def _send_telemetry(
        self, cyc: np.ndarray, idx_all: list[rr.TimeColumn], tel: list[dict[str, dict[str, Any]]]
    ) -> None:
        """Per module and key: numbers as scalars, texts when they change, ``top_rules`` as a
        text document of the ranked rules (when the ranking changes) plus one strength
        series per rank."""
        modules = dict.fromkeys(k for t in tel for k in t)
        everywhere = np.arange(len(tel))
        for module in modules:
            rows = [i for i, t in enumerate(tel) if module in t]
            infos = [tel[i][module] for i in rows]
            keys = dict.fromkeys(k for info in infos[:1] for k in info)
            if any(info.keys() != keys.keys() for info in infos):
                keys = dict.fromkeys(k for info in infos for k in info)
            sel_all = everywhere if len(rows) == len(tel) else np.asarray(rows)
            base = f"lcs/{module}"
            for key in keys:
                if all(key in info for info in infos):
                    sel, vals = sel_all, [info[key] for info in infos]
                    idx = idx_all if sel is everywhere else None
                else:
                    idx = None
                    pick = [
                        (r, info[key]) for r, info in zip(rows, infos, strict=True) if key in info
                    ]
                    sel = np.asarray([r for r, _ in pick])
                    vals = [v for _, v in pick]
                c = cyc[sel]
                path = f"{base}/{key}"
                first = vals[0]
                idx = idx if idx is not None else self._index(c)
                if key == "top_rules":
                    self._send_top_rules(base, c, idx, vals)
                elif isinstance(first, str):
                    self._send_changes(path, c, [str(v) for v in vals], rr.TextLog)
                elif isinstance(first, (int, float, np.number, np.bool_)):
                    try:
                        arr = np.asarray(vals, dtype=np.float64)
                    except (TypeError, ValueError):
                        continue  # not numbers after all: nothing sensible to plot
                    if isinstance(first, (bool, np.bool_)) and path not in self._series_done:
                        self._series_done.add(path)
                        self.rec.log(
                            path, rr.SeriesLines(interpolation_mode="StepAfter"), static=True
                        )
                    self.rec.send_columns(path, idx, rr.Scalars.columns(scalars=arr))

    def _send_top_rules(self, base: str, c: np.ndarray, idx: list, vals: list) -> None:
        path = f"{base}/top_rules"
        last = self._last_text.get(path)
        keep: list[int] = []
        texts: list[str] = []
        strengths: list[float] = []
        lengths = []
        ranking = self._last_ranking.get(path)
        for i, v in enumerate(vals):
            pairs = v or ()
            rules = tuple(r for r, _ in pairs)
            if rules != ranking:
                ranking = rules
                text = "\n".join([f"{k}. {r}" for k, r in enumerate(rules, 1)]) or "(no rules)"
                if text != last:
                    keep.append(i)
                    texts.append(text)
                    last = text
            strengths += [s for _, s in pairs]
            lengths.append(len(pairs))
        self._last_ranking[path] = ranking
        self._last_text[path] = last
        if keep:
            self.rec.send_columns(
                path, self._index(c[np.asarray(keep)]), rr.TextDocument.columns(text=texts)
            )
        self.rec.send_columns(
            f"{base}/top_values",
            idx,
            rr.Scalars.columns(scalars=np.asarray(strengths, dtype=np.float64)).partition(lengths),
        )

    def _index(self, c: np.ndarray) -> list[rr.TimeColumn]:
        """The ``cycle`` and ``sim_time`` columns of the cycles ``c``."""
        return [
            rr.TimeColumn("cycle", sequence=c),
            rr.TimeColumn("sim_time", duration=c * self.period),
        ]


def rule_snapshot(name: str, cycle: int, rows: Sequence[Mapping[str, Any]]) -> str:
    """A markdown table of a learner's rules that have acted, best first (at most
    :data:`SNAPSHOT_RULES` rows); the columns are the rule table's own."""
    acted = [r for r in rows if r.get("experience", 1)]
    key = "strength" if acted and "strength" in acted[0] else "prediction"
    acted.sort(key=lambda r: -float(r.get(key, 0.0)))
    shown = acted[:SNAPSHOT_RULES]
    head = f"**{name}**, cycle {cycle}: {len(acted)} of {len(rows)} rules have acted"
    if not shown:
        return head + "."
    cols = list(shown[0])
    lines = [head, "", "| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    for r in shown:
        cells = [f"{v:.4g}" if isinstance(v, float) else f"`{v}`" if k == "rule" else str(v)
                 for k, v in r.items()]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _segments(points: np.ndarray) -> pa.Array:
    """Arrow line strips of 2 points each from an ``(n, 2, 2)`` array (rerun's converter
    loops in Python per strip; this builds the same array in one go)."""
    n = len(points)
    inner = Vec2DBatch(np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 2))
    offsets = pa.array(np.arange(0, 2 * n + 1, 2, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, inner.as_arrow_array(), type=_STRIP_TYPE)


def _getter(names: Sequence[str]) -> Callable[[Mapping[str, int]], tuple[int, ...]]:
    """A fast ``messages -> tuple of values in names order``."""
    if not names:
        return lambda msgs: ()
    if len(names) == 1:
        get = itemgetter(names[0])
        return lambda msgs: (get(msgs),)
    return itemgetter(*names)


def replay(run_dir: str | os.PathLike, out: str | os.PathLike | None = None) -> tuple[str, int]:
    """Re-create a recording from a finished run's ``episode.csv`` and ``metrics.json``.

    The world is rebuilt from the config in ``metrics.json``; positions, motor messages,
    judgements and messages come from ``episode.csv`` (positions to its 4 decimals); the
    sensor rays are recomputed by placing the robot and the sources at the recorded
    positions (geometric readings; a run's sensor noise is not reproduced). Controller
    telemetry is not in a run's files, so a replay has no ``lcs/`` entities.

    Args:
        run_dir: the folder ``animat run`` wrote.
        out: the ``.rrd`` to write (default ``RUN_DIR/replay.rrd``; it never overwrites a
            run's own ``episode.rrd`` unless told to).

    Returns:
        The recording's path and the number of cycles in it.

    Raises:
        FileNotFoundError: when ``run_dir`` or one of its files is missing.
        ValueError: when a file is malformed.
    """
    import dataclasses

    from animat.episode_csv import read_episode, read_text
    from robot.config import from_dict
    from robot.sim import SimRobot
    from robot.worlds import WorldConfig

    run_dir = os.fspath(run_dir)
    hint = "replay takes the folder `animat run` wrote, e.g. runs/light-circle-seed0"
    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"no run folder {run_dir}; {hint}")
    paths = {f: os.path.join(run_dir, f) for f in ("metrics.json", "episode.csv")}
    for f, p in paths.items():
        if not os.path.isfile(p):
            raise FileNotFoundError(f"{run_dir} has no {f}; {hint}")
    text = read_text(paths["metrics.json"], "metrics")
    try:
        metrics = json.loads(text)
        config = metrics["config"]
        world_keys = {f.name for f in dataclasses.fields(WorldConfig)}
        world = from_dict(WorldConfig, {k: v for k, v in config.items() if k in world_keys})
        preset, seed = str(metrics["preset"]), int(metrics["seed"])
        controller = str(metrics.get("controller", "unknown"))
    except (KeyError, TypeError, AttributeError, ValueError, OverflowError, RecursionError) as exc:
        raise ValueError(f"{paths['metrics.json']} is not a run's metrics file ({exc})") from None
    episode = read_episode(paths["episode.csv"])
    rows = episode.rows
    if not rows:
        raise ValueError(f"{paths['episode.csv']} has no cycles to replay")
    out = os.fspath(out) if out is not None else os.path.join(run_dir, "replay.rrd")
    rid = str(
        uuid.uuid5(
            ID_NAMESPACE, "replay:" + recording_id(preset, seed, controller, len(rows), config)
        )
    )
    rec = Recorder(out, name=preset, cycles=len(rows), controller=controller, rec_id=rid)
    with SimRobot(world, seed=seed) as robot:
        if tuple(robot.sources) != episode.sources:
            raise ValueError(
                f"{paths['episode.csv']} has sources {list(episode.sources)} but the world of "
                f"{paths['metrics.json']} has {list(robot.sources)}"
            )
        names = list(episode.message_names)
        rec.start(robot, world, seed, controller, config, message_names=names,
                  widths=episode.widths)  # fmt: skip
        lim = world.arena.half_size - 0.1
        try:
            for row in rows:
                x, y = row.robot
                src = [row.sources[s] for s in robot.sources]
                for s, (sx, sy) in zip(robot.sources, src, strict=True):
                    robot.set_position(s, sx, sy)
                obs = robot.set_position("robot", min(max(x, -lim), lim), min(max(y, -lim), lim))
                rays = [obs.raw[m] for m in rec.ray_names]
                judged = (row.correct, row.reward, row.behaviour)
                rec.add(row.cycle, (x, y), src, rays, row.messages, row.motor, judged)
        except BaseException:
            rec.close()
            with contextlib.suppress(OSError):
                os.remove(out)
            raise
        rec.close()
    return out, len(rows)
