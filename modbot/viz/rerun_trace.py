"""Traces stage: step records of episodes → a Rerun recording (.rrd). The only module that imports
rerun (pinned in pyproject.toml: its API moves between releases).

Per control step it keeps arrays (cheap appends); at the end of each episode it sends them as
columns, so recording costs little over the episode itself. Layout:

* `world/bodies/<body>`: each body's pose; its geoms (MuJoCo's own meshes and boxes, as
  simulated) are logged once beneath it; `world/grip_point` the grip point;
* `agents/<agent>/{q, qd_ref, qd, tau_cmd, tau_applied}` (one column per joint of the agent:
  angle [rad], velocity reference and actual velocity [rad/s], commanded and applied torque
  [N·m]) and `agents/<agent>/action` (one column per DoF): time series grouped by agent cluster;
* `task/{reward, phase, success, grasp, lift}`, `task/terms` (one column per reward term),
  `meta/weights` (the meta-agent's weight of each agent);
* `faults/log` (text log) and `faults/active` (1 while any fault is active);
* timelines `step` (control steps, counted across episodes) and `sim_time` [s].
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from modbot.envs.manipulator import ManipulatorEnv, xyzw
from modbot.sim.indices import as_slice




class TraceRecorder:
    def __init__(self, env: ManipulatorEnv, groups: dict[str, list[int]], path: Path,
                 application_id: str = "modbot"):
        self.env = env
        self.groups = groups  # agent → action indices it drives
        self.rec = rr.RecordingStream(application_id)
        self.rec.save(str(path))
        self.path = Path(path)
        self.step_offset = 0
        self.has_thresholds = False  # set once a step brings diagnosis thresholds (kept after)
        m = env.model
        # Bodies to animate: the robot's links and the cube.
        robot_bodies = sorted({int(m.geom_bodyid[g]) for g in env.index.robot_geoms})
        self.bodies = np.array(robot_bodies + [env.index.cube_body])  # an array: fast gathers
        idx = env.index
        self._qpos, self._qvel, self._act = (as_slice(idx.arm_qpos), as_slice(idx.arm_qvel),
                                             as_slice(idx.arm_actuator))
        self._log_static_geometry()
        self.rec.send_blueprint(self.blueprint())
        self._reset_buffers()

    # ----------------------------------------------------------------------------- static
    def _log_static_geometry(self) -> None:
        m, rec = self.env.model, self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/grip_point", rr.Points3D.from_fields(radii=0.008, colors=[255, 60, 60]),
                static=True)
        for b in self.bodies.tolist():
            for g in range(m.ngeom):
                if m.geom_bodyid[g] != b:
                    continue
                visual = m.geom_group[g] == 2 or b == self.env.index.cube_body
                if not visual:
                    continue
                path = f"world/bodies/{m.body(b).name}/geom{g}"
                rec.log(path, rr.Transform3D(translation=m.geom_pos[g],
                                             quaternion=xyzw(m.geom_quat[g])), static=True)
                color = (np.asarray(m.geom_rgba[g][:3]) * 255).astype(np.uint8)
                gtype = m.geom_type[g]
                if gtype == mujoco.mjtGeom.mjGEOM_MESH:
                    mid = m.geom_dataid[g]
                    v0, nv = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
                    f0, nf = m.mesh_faceadr[mid], m.mesh_facenum[mid]
                    rec.log(path, rr.Mesh3D(vertex_positions=m.mesh_vert[v0:v0 + nv],
                                            triangle_indices=m.mesh_face[f0:f0 + nf],
                                            albedo_factor=color), static=True)
                elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
                    rec.log(path, rr.Boxes3D(half_sizes=[m.geom_size[g]], colors=[color],
                                             fill_mode="solid"), static=True)
        table = self.env.index.table_geom
        rec.log("world/table", rr.Boxes3D(centers=[m.geom_pos[table]],
                                          half_sizes=[m.geom_size[table]],
                                          colors=[[140, 107, 77]], fill_mode="solid"), static=True)

    # Per agent, one panel per physical quantity, so that no panel mixes units: the angles
    # [rad], the velocity reference against the velocity [rad/s], the commanded against the
    # applied torque [N·m], the actions, and the fault window (1 while a fault is active) on
    # the same time axis below them. Legends are off (they covered the lines); hovering a line
    # names it.
    _PANELS = (("joint angles [rad]", ("q",)),
               ("velocity reference vs velocity [rad/s]", ("qd_ref", "qd")),
               ("torque commanded vs applied [N·m]", ("tau_cmd", "tau_applied")),
               ("momentum-observer residual [N·m]", ("residual", "threshold", "neg_threshold")),
               ("actions [-1, 1]", ("action",)))

    def blueprint(self) -> rrb.Blueprint:
        hidden = rrb.PlotLegend(visible=False)
        columns = []
        for agent in self.groups:
            panels = [rrb.TimeSeriesView(origin=f"agents/{agent}", name=f"{agent}: {title}",
                                         contents=[f"agents/{agent}/{q}" for q in quantities],
                                         plot_legend=hidden)
                      for title, quantities in self._PANELS]
            panels.append(rrb.TimeSeriesView(origin="faults/active", name=f"{agent}: fault active",
                                             plot_legend=hidden))
            columns.append(rrb.Vertical(*panels, row_shares=[3, 3, 3, 3, 2, 1]))
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(rrb.Spatial3DView(origin="world", name="scene"),
                             rrb.TimeSeriesView(origin="task", name="reward and phase"),
                             rrb.TextLogView(origin="faults", name="fault log"),
                             row_shares=[3, 2, 1]),
                *columns, column_shares=[2] + [1] * len(columns)),
            collapse_panels=True)

    # ----------------------------------------------------------------------------- steps
    # residual: the momentum observer's per-joint estimate of unexplained torque
    # (modbot.control.observer; 0 where the observer is off)
    # threshold, neg_threshold: ± the diagnosis threshold of the step's regime, where a
    # calibration is given (modbot record --calibration); left out of the trace otherwise
    _QUANTITIES = ("q", "qd_ref", "qd", "tau_cmd", "tau_applied", "residual", "threshold",
                   "neg_threshold")

    def _reset_buffers(self) -> None:
        # Preallocated for an episode (grown if one runs longer): a recorded step costs a few
        # slice copies, not a concatenation and fancy-indexed gathers.
        k, d = self.env.n_arm, self.env.data
        self._capacity = self.env.episode_steps + 1
        self._rows = np.empty((self._capacity, 8 * k + self.env.action_space.shape[0]))
        self._pos = np.empty((self._capacity,) + d.xpos.shape)  # every body; selected at the end
        self._quat = np.empty((self._capacity,) + d.xquat.shape)
        self._grip = np.empty((self._capacity, 3))
        self.n_rows = self.n_poses = 0
        self.scalars: list[tuple[float, ...]] = []  # reward, phase, success, grasp, lift, faults
        self.terms: list[list[float]] = []
        self.term_names: list[str] = []
        self.meta: list[np.ndarray] = []
        self.events: list[tuple[int, str]] = []
        self.detected_at: int | None = None

    def _grow(self) -> None:
        self._capacity *= 2
        for name in ("_rows", "_pos", "_quat", "_grip"):
            old = getattr(self, name)
            new = np.empty((self._capacity,) + old.shape[1:])
            new[:len(old)] = old
            setattr(self, name, new)

    def begin_episode(self, episode: int, seed: int) -> None:
        self._reset_buffers()
        self.events.append((0, f"episode {episode} (seed {seed}) starts"))
        self._record_pose()

    def _record_pose(self) -> None:
        d, i = self.env.data, self.n_poses
        if i >= self._capacity:
            self._grow()
        self._pos[i] = d.xpos
        self._quat[i] = d.xquat
        self._grip[i] = d.site_xpos[self.env.index.grip_site]
        self.n_poses = i + 1

    def record_step(self, action: np.ndarray, reward: float, info: dict[str, Any],
                    meta_weights: np.ndarray | None = None) -> None:
        """After `env.step(action)`: the state it reached and what produced it (cheap: a few
        slice copies per step; the columns are sent at the end of the episode)."""
        env, d = self.env, self.env.data
        if self.n_rows >= self._capacity:
            self._grow()
        row, k = self._rows[self.n_rows], env.n_arm
        row[:k] = d.qpos[self._qpos]
        row[k:2 * k] = env.last_ref
        row[2 * k:3 * k] = d.qvel[self._qvel]
        row[3 * k:4 * k] = env.last_commanded_torque
        row[4 * k:5 * k] = d.actuator_force[self._act]
        row[5 * k:6 * k] = info.get("residual", 0.0)
        threshold = info.get("residual_threshold")
        if threshold is not None:
            self.has_thresholds = True
        row[6 * k:7 * k] = np.nan if threshold is None else threshold
        row[7 * k:8 * k] = np.nan if threshold is None else -np.asarray(threshold)
        row[8 * k:] = action
        self.n_rows += 1
        self.scalars.append((reward, info.get("phase") == "lift", bool(info.get("success")),
                             bool(info.get("grasp")), info.get("lift", 0.0),
                             bool(info.get("faults"))))
        terms = info.get("reward_terms")
        if terms:
            if not self.term_names:
                self.term_names = list(terms)
            self.terms.append(list(terms.values()))
        if meta_weights is not None:
            self.meta.append(meta_weights.copy())
        if info.get("fault_events"):
            self.fault_events(info)
        if info.get("diagnosis"):  # the step a diagnoser detected a fault (modbot record
            self.detected_at = self.n_rows  # --calibration): a marker and the fault log
            self.events.append((self.n_rows, f"diagnosis: {info['diagnosis']}"))
        self._record_pose()

    def fault_events(self, info: dict[str, Any]) -> None:
        """Fault onsets and ends from a reset's or a step's info, for the fault log."""
        for event in info.get("fault_events", []):
            self.events.append((event["step"], f"fault {event['fault']}: {event['event']} at "
                                               f"step {event['step']}"))

    def end_episode(self) -> None:
        rec, env = self.rec, self.env
        n = self.n_rows
        if n == 0:
            return
        steps = self.step_offset + np.arange(1, n + 1)
        dt = env.control_dt
        index = [rr.TimeColumn("step", sequence=steps),
                 rr.TimeColumn("sim_time", duration=steps * dt)]

        def series(path: str, values: np.ndarray) -> None:
            rec.send_columns(path, indexes=index,
                             columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))

        rows = self._rows[:n]
        k = env.n_arm
        names = [s.name for s in env.action_slices]
        for agent, dofs in self.groups.items():
            joints = [i for i in dofs if i < k]
            for q, quantity in enumerate(self._QUANTITIES):
                if "threshold" in quantity and not self.has_thresholds:
                    continue
                if joints:  # one entity per quantity, one column per joint of the agent
                    series(f"agents/{agent}/{quantity}", rows[:, q * k + np.array(joints)])
            series(f"agents/{agent}/action", rows[:, 8 * k + np.array(dofs)])
        scalars = np.array(self.scalars, dtype=float)
        for c, key in enumerate(("reward", "phase", "success", "grasp", "lift")):
            series(f"task/{key}", scalars[:, c])
        series("faults/active", scalars[:, 5])
        if self.detected_at is not None:  # 0 before the diagnosis, 1 from it on
            series("faults/detected", (np.arange(n) >= self.detected_at - 1).astype(float))
        if self.terms:
            series("task/terms", np.array(self.terms))
        if self.meta:
            series("meta/weights", np.array(self.meta))
        if self.step_offset == 0:
            self._name_series(names, k)
        # Poses: one more sample than steps (the state after reset at step offset).
        pose_steps = self.step_offset + np.arange(0, n + 1)
        pose_index = [rr.TimeColumn("step", sequence=pose_steps),
                      rr.TimeColumn("sim_time", duration=pose_steps * dt)]
        pos = self._pos[:n + 1][:, self.bodies]
        quat = xyzw(self._quat[:n + 1][:, self.bodies])
        for j, body in enumerate(self.bodies.tolist()):
            rec.send_columns(f"world/bodies/{env.model.body(body).name}", indexes=pose_index,
                             columns=rr.Transform3D.columns(translation=pos[:, j],
                                                            quaternion=quat[:, j]))
        grips = self._grip[:n + 1]
        rec.send_columns("world/grip_point", indexes=pose_index,
                         columns=rr.Points3D.columns(positions=grips).partition([1] * len(grips)))
        for step, text in self.events:
            rec.set_time("step", sequence=self.step_offset + step)
            rec.set_time("sim_time", duration=(self.step_offset + step) * dt)
            rec.log("faults/log", rr.TextLog(text, level="WARN" if "fault" in text else "INFO"))
        self.step_offset += n + 1

    def _name_series(self, names: list[str], k: int) -> None:
        """Legend names of the multi-column series (static)."""
        for agent, dofs in self.groups.items():
            joints = [names[i] for i in dofs if i < k]
            for quantity in self._QUANTITIES:
                if "threshold" in quantity and not self.has_thresholds:
                    continue
                if joints:
                    self.rec.log(f"agents/{agent}/{quantity}",
                                 rr.SeriesLines(names=[f"{j} {quantity}" for j in joints]),
                                 static=True)
            self.rec.log(f"agents/{agent}/action",
                         rr.SeriesLines(names=[names[i] for i in dofs]), static=True)
        if self.term_names:
            self.rec.log("task/terms", rr.SeriesLines(names=self.term_names), static=True)
        if self.meta:
            self.rec.log("meta/weights", rr.SeriesLines(names=list(self.groups)), static=True)

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


def read_series(path: Path, entity: str) -> tuple[list[int], list[list[float]]]:
    """(steps, values per step) of a scalar entity in an .rrd file, read back with Rerun's own
    reader (one value per column of a multi-column series)."""
    from rerun.chunk import RrdReader

    steps, values = [], []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path != "/" + entity.strip("/"):
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "step" not in names or "Scalars:scalars" not in names:
            continue  # e.g. the static series names
        steps += batch.column(names.index("step")).to_pylist()
        values += batch.column(names.index("Scalars:scalars")).to_pylist()
    order = np.argsort(steps, kind="stable")
    return [steps[i] for i in order], [values[i] for i in order]


def read_text_log(path: Path, entity: str = "faults/log") -> list[tuple[int, str]]:
    from rerun.chunk import RrdReader

    out = []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path != "/" + entity:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        steps = batch.column(names.index("step")).to_pylist()
        texts = [t[0] for t in batch.column(names.index("TextLog:text")).to_pylist()]
        out += list(zip(steps, texts))
    return sorted(out)
