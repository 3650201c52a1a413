"""Training stage: experiment → run folder. The loop, top to bottom: observe → every learner acts
on its cluster → one env step → every learner stores its transition and trains on its own
schedule → periodic evaluation (CSV, TensorBoard) and atomic checkpoints.

Run folder: `config.yaml`, `versions.json`, `metrics.csv`, `evaluations.jsonl` (written by
modbot.train.run_folder), `tb/` (TensorBoard), `checkpoints/step_<N>/` and `checkpoints/latest`.
Ctrl-C or SIGTERM finishes the episode, saves a checkpoint and exits; `--resume` continues from
the latest checkpoint exactly as the uninterrupted run would have gone on.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from tqdm import tqdm

from modbot.errors import UserError
from modbot.envs import make_env
from modbot.spec.experiment import ExperimentSpec
from modbot.train.checkpoint_files import (RANDOM_STATE, load_random_state, read_arrays,
                                           read_state, save_random_state, verify_manifest,
                                           write_manifest)
from modbot.train.demonstrations import collect_demonstrations
from modbot.train.evaluation import evaluate_system
from modbot.train.sac_files import model_path, moment_arrays, moments_from_arrays
from modbot.train.normalizer import ObservationNormalizer
from modbot.train.transfer import apply_transfer, transfer_frozen
from modbot.train.policy import system_policy
from modbot.files import fsync_folder, hold_folder, release_folder, write_atomic
from modbot.train.run_folder import RunLogs, versions, written_by
from modbot.train.stacked_sac import NotStackable, StackedSAC
from modbot.spec.experiment import load_env_for
from modbot.train.system import LearningSystem, build_system
from modbot.viz.record import record

CHECKPOINTS = "checkpoints"
STACKED_STATE = "stacked_sac_optimizers.npz"  # the trainer's stacked update's Adam moments


class TrainingInterrupted(Exception):
    def __init__(self, step: int, run_dir: Path):
        super().__init__(f"interrupted at step {step}; checkpoint saved in {run_dir}. "
                         f"Continue with: modbot train ... --out {run_dir} --resume")
        self.step = step


def resolved_config(system: LearningSystem, spec: ExperimentSpec | None = None) -> dict[str, Any]:
    return {"experiment": (spec or system.spec).model_dump(mode="json"),
            "env": system.env.spec_config.model_dump(mode="json"),
            "partition": system.partition_spec.model_dump(mode="json")}


class Trainer:
    """`train(total_steps)` runs the loop. Adaptation (modbot.faults.adapt) passes a restored
    `system`, fault-injected `train_env` / `eval_env`, the `frozen` learners (they act
    deterministically and never train) and `extra_config` for config.yaml."""

    def __init__(self, spec: ExperimentSpec, run_dir: Path, resume: bool = False,
                 progress: bool = True, system: LearningSystem | None = None,
                 train_env=None, eval_env=None, frozen: frozenset[str] = frozenset(),
                 extra_config: dict[str, Any] | None = None, demonstration_env=None,
                 adapting: bool = False, extra_evaluations: dict[str, Any] | None = None,
                 on_episode_start=None):
        """`extra_evaluations`: name → env, each scored beside the nominal evaluation on the
        same episode seeds (metrics columns success_rate_<name>, eval_return_<name>);
        `on_episode_start(step)`: called before each training episode's reset (a curriculum
        reads the step there). Fault-randomized training (train.faults) gets both from
        modbot.faults.randomized.train_run_with_faults."""
        self.spec, self.run_dir, self.progress = spec, Path(run_dir), progress
        th.set_num_threads(1)  # one torch thread per training process: faster here
        th.manual_seed(spec.seed)
        self.system = system or build_system(spec)
        if spec.train.faults is not None and train_env is None:
            raise UserError(f"{spec.where()}: key 'train.faults': fault-randomized training "
                            "starts from modbot.faults.randomized.train_run_with_faults (as "
                            "`modbot train` and studies do), which builds its envs.")
        self.train_env = train_env or self.system.env
        self.extra_evaluations = dict(extra_evaluations or {})
        self.on_episode_start = on_episode_start
        # The evaluation env: the run's own env spec (as recorded, on --resume too) unless
        # the experiment names another evaluation preset.
        self.eval_env = eval_env or make_env(
            self.system.env.spec_config if spec.evaluation.preset is None
            else load_env_for(spec, spec.evaluation.preset))
        # A transfer (experiment key `transfer`, modbot/train/transfer.py) freezes the agents
        # it brings, unless it says otherwise; it is loaded once, at the run's start.
        self.frozen = frozenset(frozen) | transfer_frozen(spec)
        self.extra_config = extra_config or {}
        if spec.transfer is not None and not resume:
            self.extra_config = {**self.extra_config,
                                 **apply_transfer(self.system, spec, self.run_dir)}
        # Where the scripted expert's demonstrations are recorded (default: the training env's
        # nominal base env); when adapting, the normalizer is the parent's and demonstrations
        # do not update it.
        self.demonstration_env = demonstration_env
        self.adapting = adapting
        self.step = 0
        self.episode = 0
        self.logs = RunLogs(self.run_dir)  # metrics.csv, evaluations.jsonl
        self.first_success_step: int | None = None
        self._wall_before = 0.0  # wall time of the parts of the run before a --resume [s]
        self.stopped_early = False  # train.stop_when held
        self._recent_success: list[float] = []
        self._resumed_from: Path | None = None
        self._random_state: Path | None = None  # set by a resume's checkpoint load
        self._started: float | None = None  # time.monotonic() when the loop (re)started
        # One process at a time writes a run folder: from here (a resume rewrites the logs)
        # to the end of train().
        self._lock = hold_folder(self.run_dir, "this training")
        try:
            self._prepare_folder(resume)
        except BaseException:
            release_folder(self._lock)
            raise
        # After a resume's load: the stacked update copies the loaded weights in.
        self._stacked: StackedSAC | None = self._make_stacked()
        self._stacked_stale = False  # the agents' models lag the stacked weights
        self._tb = None

    # ------------------------------------------------------------------------- run folder
    def _prepare_folder(self, resume: bool) -> None:
        ckpt_root = self.run_dir / CHECKPOINTS
        if resume:
            latest = ckpt_root / "latest"
            if not latest.is_file():
                raise UserError(f"--resume: no checkpoint in {self.run_dir} "
                                f"(missing {latest}); start without --resume.")
            self._load_checkpoint(ckpt_root / latest.read_text().strip())
            return
        if self.logs.holds_a_run():
            raise UserError(f"{self.run_dir} already holds a run; pass --resume to continue it, "
                            "or choose another --out.")
        ckpt_root.mkdir(parents=True, exist_ok=True)
        write_atomic(self.run_dir / "config.yaml",
                     yaml.safe_dump({**resolved_config(self.system, self.spec), **self.extra_config},
                                    sort_keys=False))
        write_atomic(self.run_dir / "versions.json", json.dumps(versions(), indent=2))
        write_atomic(self.run_dir / "seed.txt", f"{self.spec.seed}\n")

    def _tensorboard(self):
        if self._tb is None:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(self.run_dir / "tb"))
        return self._tb

    # ------------------------------------------------------------------------- checkpoints
    def save_checkpoint(self) -> Path:
        root = self.run_dir / CHECKPOINTS
        final = root / f"step_{self.step:010d}"
        tmp = root / f"step_{self.step:010d}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        with_buffer = self.spec.train.save_replay_buffers
        self._sync_stacked()
        for learner in self.system.learners:
            learner.save(tmp, with_buffer)
        self.system.normalizer.save(tmp / "normalizer.npz")
        if self._stacked is not None:  # the stacked update's Adam moments, as plain arrays
            np.savez(tmp / STACKED_STATE, **moment_arrays(self._stacked.optimizer_state()))
        save_random_state(tmp / RANDOM_STATE, self.system)
        returns = getattr(self, "_train_returns", [])
        state = {"step": self.step, "episode": self.episode,
                 "first_success_step": self.first_success_step, "wall_s": self.wall_s,
                 "stopped_early": self.stopped_early,
                 # what metrics.csv's training-return columns need after a resume
                 "recent_train_returns": [float(r) for r in returns[-10:]],
                 "max_train_return": float(max(returns)) if returns else None}
        (tmp / "state.json").write_text(json.dumps(state))
        write_manifest(tmp)  # last: sizes and hashes of everything above
        shutil.rmtree(final, ignore_errors=True)
        os.replace(tmp, final)
        fsync_folder(root)  # the renamed checkpoint is on disk before `latest` names it
        write_atomic(root / "latest", final.name + "\n")
        kept = sorted(p for p in root.glob("step_*") if p.is_dir() and not p.name.endswith(".tmp"))
        for old in kept[: -self.spec.train.keep_checkpoints]:
            shutil.rmtree(old, ignore_errors=True)
        return final

    def _load_checkpoint(self, folder: Path) -> None:
        if not (folder / "state.json").is_file():
            raise UserError(f"checkpoint {folder} is incomplete (no state.json).")
        verify_manifest(folder)
        state = read_state(folder)
        with_buffer = self.spec.train.save_replay_buffers
        for learner in self.system.learners:
            path = model_path(folder, learner.name)
            if path is None:
                raise UserError(f"checkpoint {folder} has no model for agent '{learner.name}' "
                                "(was it made by another experiment?).")
            if learner.algorithm == "sac" and path.suffix == ".zip":
                raise UserError(
                    f"{path}: an SB3 checkpoint of modbot {written_by(self.run_dir)}, before "
                    "modbot's own SAC; its training resumes on that version. Its policy still "
                    "loads here (modbot evaluate, adapt, export), or start a new run.")
            learner.load(folder, with_buffer)
        self.system.normalizer = ObservationNormalizer.load(
            folder / "normalizer.npz", self.system.env.observation_space.shape[0])
        if self.spec.transfer is not None:  # the transferred statistics stay as they came
            self.system.normalizer.enabled_updates = False
        self._resumed_from = folder
        self.step, self.episode = state["step"], state["episode"]
        self.first_success_step = state.get("first_success_step")
        self._wall_before = float(state.get("wall_s", 0.0))
        self.stopped_early = bool(state.get("stopped_early", False))
        self._returns_before = (state.get("recent_train_returns", []), state.get("max_train_return"))
        # Applied when the loop starts (building the stacked update would consume some first).
        self._random_state = folder / RANDOM_STATE if (folder / RANDOM_STATE).is_file() else None
        self._recent_success = self.logs.truncate(self.step)

    # ------------------------------------------------------------------------- stacked updates
    def _make_stacked(self) -> StackedSAC | None:
        """One stacked update for every agent (train.sac_updates: stacked, or auto where every
        learner qualifies), after any load."""
        mode = self.spec.train.sac_updates
        if mode == "separate" or self.frozen:
            return None  # adaptation trains some agents only: separate updates
        slots = self.system.slots
        learners = [s.learner for s in slots]
        why = None
        if self.system.meta is not None or any(l.algorithm != "sac" for l in learners):
            why = "every learner must be SAC (no PPO, no meta-agent)"
        elif len({(l.train_freq, l.gradient_steps, l.learning_starts) for l in learners}) > 1:
            why = "every agent needs the same train_freq, gradient_steps and learning_starts"
        else:
            try:
                stacked = StackedSAC([l.model for l in learners],
                                     averaged_actors=[l.averaged_actor for l in learners])
            except NotStackable as exc:
                why = str(exc)
        if why and mode == "auto":
            return None  # each agent's own update
        if why:
            raise UserError(f"{self.spec.where()}: key 'train.sac_updates' (stacked): {why}. "
                            "Use sac_updates: separate (or auto: stacked where it applies).")
        state = None if self._resumed_from is None else self._resumed_from / STACKED_STATE
        if state is not None and state.is_file():
            moments = moments_from_arrays(
                read_arrays(state, "the stacked update's Adam moments"), "", state)
            if moments is None:
                raise UserError(f"{state}: no Adam moments in it; damaged.")
            try:
                stacked.load_optimizer_state(moments, str(state))
            except (ValueError, TypeError, RuntimeError) as exc:
                raise UserError(f"{state}: {exc}; the checkpoint belongs to another experiment "
                                "or is damaged.") from None
        return stacked

    def _stacked_update(self) -> None:
        lead = self.system.slots[0].learner
        if not lead.ready(self.step):
            return
        # The agents' models (what saving, evaluation and deterministic actions read) are brought
        # up to date when read (_sync_stacked), not after every step; a joint-action critic
        # reads the others' deterministic actions every step.
        joint = self.system.has_joint_critic
        losses = self._stacked.train(lead.gradient_steps, copy_out=joint)
        for i, slot in enumerate(self.system.slots):
            slot.learner.after_stacked_update({k: float(v[i]) for k, v in losses.items()})
            if joint:
                slot.learner.weights_changed()
        self._stacked_stale = not joint

    def _sync_stacked(self) -> None:
        """The agents' models ← the stacked update's weights, where they have moved since."""
        if self._stacked is not None and self._stacked_stale:
            self._stacked.copy_out()
            for slot in self.system.slots:
                slot.learner.weights_changed()
            self._stacked_stale = False

    def _stacked_act(self, inputs: list[np.ndarray]) -> list[np.ndarray]:
        """Every agent's exploring action from the stacked weights in one pass (uniform random
        before learning_starts, as each learner's own `act`)."""
        learners = [s.learner for s in self.system.slots]
        if self.step < learners[0].learning_starts:
            return [l.act(x, self.step) for l, x in zip(learners, inputs)]
        return self._stacked.act(inputs)

    # ------------------------------------------------------------------------- demonstrations
    def load_demonstrations(self, update_normalizer: bool, record: bool = True) -> None:
        """Record the scripted expert's episodes (deterministic: a resumed run records the same
        ones) and give each learner its cut; a fresh run also feeds their observations to the
        normalizer, so that the first batches are normalized with statistics that include them."""
        demo_spec = self.spec.demonstrations
        demos = collect_demonstrations(self.demonstration_env or self.system.env, demo_spec,
                                       self.spec.seed)
        if update_normalizer:
            for obs in demos.observations:
                self.system.normalizer.update(obs)
        if record:
            write_atomic(self.run_dir / "demonstrations.json",
                         json.dumps({**demos.summary(), **demo_spec.model_dump()}, indent=2))
        self.system.load_demonstrations(demos, demo_spec.batch_share)
        if self.progress:
            print(f"{self.spec.name}: {demos.episodes} demonstration episodes of the scripted "
                  f"expert ({demos.successes} successful, mean return {demos.mean_return:.1f}), "
                  f"{demo_spec.batch_share:.0%} of every batch", file=sys.stderr, flush=True)

    # ------------------------------------------------------------------------- evaluation
    @property
    def wall_s(self) -> float:
        """Wall time of the training loop so far [s], over every resumed part of the run."""
        return self._wall_before if self._started is None else time.monotonic() - self._started

    def evaluate(self) -> dict[str, Any]:
        ev = self.spec.evaluation
        self._sync_stacked()
        result = evaluate_system(self.system, self.eval_env, ev.episodes, ev.seed)
        self.logs.append_episodes(self.step, result["episodes"])  # for paired comparisons
        self._recent_success.append(result["success_rate"])
        if result["success_rate"] > 0 and self.first_success_step is None:
            self.first_success_step = self.step
        row: dict[str, Any] = {
            "step": self.step, "episodes": self.episode,
            "eval_return": result["mean_return"], "eval_return_std": result["std_return"],
            "success_rate": result["success_rate"],
            "success_ci_low": result["success_ci95"][0], "success_ci_high": result["success_ci95"][1],
            "first_success_step": self.first_success_step if self.first_success_step is not None else "",
            "train_return": np.mean(self._train_returns[-10:]) if self._train_returns else "",
            # The paper's Table 1 statistic: the best single training episode so far.
            "max_train_episode_return": max(self._train_returns) if self._train_returns else "",
            "wall_s": round(self.wall_s, 1),
        }
        averaging = [l for l in self.system.learners if getattr(l, "averaged_actor", None) is not None]
        if averaging:  # the current (not averaged) weights too, on the same episodes
            if _averages_are_current(averaging):
                current = result  # the same policy on the same episodes: no second pass
            else:
                for learner in averaging:
                    learner.deploy_average = False
                try:
                    current = evaluate_system(self.system, self.eval_env, ev.episodes, ev.seed)
                finally:
                    for learner in averaging:
                        learner.deploy_average = True
            row["success_rate_current_actor"] = current["success_rate"]
            row["eval_return_current_actor"] = current["mean_return"]
        for name, env in self.extra_evaluations.items():  # e.g. faulted, on the same seeds
            other = evaluate_system(self.system, env, ev.episodes, ev.seed)
            row[f"success_rate_{name}"] = other["success_rate"]
            row[f"eval_return_{name}"] = other["mean_return"]
        for k, v in sorted(result["reward_terms"].items()):
            row[f"term_{k}"] = v
        for learner in self.system.learners:
            for k, v in sorted(learner.losses.items()):
                row[f"{learner.name}/{k}"] = v
        self.logs.append_metrics(row)
        tb = self._tensorboard()
        for k, v in row.items():
            if isinstance(v, (int, float, np.floating)) and k not in ("step",):
                tb.add_scalar(k if "/" in k else f"eval/{k}", float(v), self.step)
        tb.flush()
        return result

    def _stop_reached(self) -> bool:
        rule = self.spec.train.stop_when
        if rule is None or len(self._recent_success) < rule.consecutive:
            return False
        return min(self._recent_success[-rule.consecutive:]) >= rule.success_rate

    def trace_episode(self) -> Path:
        """One deterministic evaluation episode as a Rerun trace (traces/episode_<N>.rrd)."""
        out = self.run_dir / "traces" / f"episode_{self.episode:07d}.rrd"
        self._sync_stacked()
        record(system_policy(self.system), out, self.eval_env, episodes=1,
               seed=self.spec.evaluation.seed)
        return out

    # ------------------------------------------------------------------------- the loop
    def train(self, total_steps: int) -> dict[str, Any]:
        if self._lock is None or self._lock.closed:  # a second train() on this Trainer
            self._lock = hold_folder(self.run_dir, "this training")
        try:
            return self._train(total_steps)
        finally:
            release_folder(self._lock)

    def _train(self, total_steps: int) -> dict[str, Any]:
        system, env = self.system, self.train_env
        spec = self.spec
        frozen = self.frozen
        self._train_returns: list[float] = []
        recent, best = getattr(self, "_returns_before", ([], None))
        if best is not None:  # resumed: the best return, then the last ten, so that both
            # metrics columns (max over all episodes, mean of the last ten) continue exactly
            self._train_returns = ([best] if best not in recent else []) + list(recent)
        interrupted = {"count": 0}

        def on_signal(signum, frame):
            interrupted["count"] += 1
            if interrupted["count"] == 1 and self.progress:
                print(f"\n{spec.name}: stopping at the end of this episode, so that the resumed "
                      "run equals an uninterrupted one (again: stop now and restart this "
                      "episode on resume)", file=sys.stderr, flush=True)

        # Ctrl-C and SIGTERM stop at the next episode boundary (a second one: at the next step),
        # where the checkpoint holds everything the loop needs to go on exactly as it would have.
        # SIGINT gets the handler even where a shell started us with it ignored (a background
        # job): `kill -INT` then still means "save and stop".
        handled = (signal.SIGINT, signal.SIGTERM)
        in_main = threading.current_thread() is threading.main_thread()
        previous = {s: signal.signal(s, on_signal) for s in handled} if in_main else {}
        bar = tqdm(total=total_steps, initial=self.step, unit="step", mininterval=1.0,
               disable=not (self.progress and sys.stderr.isatty()),
                   desc=spec.name, dynamic_ncols=True, file=sys.stderr)
        last_eval: dict[str, Any] | None = None
        self._started = time.monotonic() - self._wall_before
        try:
            if spec.demonstrations is not None:  # frozen learners get theirs but never sample
                self.load_demonstrations(update_normalizer=self.step == 0 and not self.adapting,
                                         record=self.step == 0)
            if self.step == 0:
                last_eval = self.evaluate()
            if frozen:
                system.normalizer.enabled_updates = False
            if self.on_episode_start is not None:
                self.on_episode_start(self.step)
            obs, _ = env.reset(seed=spec.seed * 1_000_003 + self.episode)
            system.reset_episode()
            episode_return, episode_step = 0.0, 0
            meta_obs = meta_reward = None
            if self._random_state is not None:  # resumed: the generators where they were
                load_random_state(self._random_state, self.system)
                self._random_state = None
            checkpoint_due = False
            while self.step < total_steps and not self.stopped_early:
                if interrupted["count"] > 1 or (interrupted["count"] and episode_step == 0):
                    raise KeyboardInterrupt
                system.normalizer.update(obs)
                views = system.observe(obs)
                for learner in system.learners:
                    learner.set_progress(self.step, total_steps)
                if system.meta is not None and episode_step % system.meta_period == 0:
                    meta_obs = system.normalizer(obs)
                    meta_action = (system.meta.deterministic_action(meta_obs)
                                   if "meta" in frozen else system.meta.act(meta_obs, self.step))
                    system.meta_weights = 0.5 * (meta_action + 1.0)
                    meta_reward = 0.0
                inputs = [system.with_actions(s, v, None) for s, v in zip(system.slots, views)]
                if self._stacked is not None:  # every agent trains: one batched pass
                    parts = self._stacked_act(inputs)
                else:
                    parts = [s.learner.deterministic_action(x) if s.learner.name in frozen
                             else s.learner.act(x, self.step)
                             for s, x in zip(system.slots, inputs)]
                action = system.joint_action(parts)
                stored = system.stored_views(obs, views)
                next_obs, reward, terminated, truncated, info = env.step(action)
                system.previous_action = action
                self.step += 1
                episode_step += 1
                episode_return += reward
                done = terminated or truncated
                next_views = system.observe(next_obs)
                next_stored = system.stored_views(next_obs, next_views)
                # A joint-action critic bootstraps on the others' current deterministic actions
                # at the next state (MADDPG's target, with the policies of collection time).
                next_action = (system.joint_action(system.deterministic_parts(next_views))
                               if system.has_joint_critic else None)
                terms = info.get("reward_terms", {})
                for slot, v, nv in zip(system.slots, stored, next_stored):
                    if slot.learner.name in frozen:
                        continue
                    executed = action[slot.action_indices]
                    x = system.with_actions(slot, v, action)
                    nx = system.with_actions(slot, nv, next_action)
                    slot.learner.store(x, executed, system.agent_reward(slot, reward, terms),
                                       nx, terminated, truncated)
                    if self._stacked is None:
                        slot.learner.after_step(self.step, nx, done)
                if self._stacked is not None:
                    self._stacked_update()
                if system.meta is not None and "meta" not in frozen:
                    meta_reward += reward
                    if done or episode_step % system.meta_period == 0:
                        next_meta_obs = system.normalizer(next_obs)
                        system.meta.store(meta_obs, meta_action, meta_reward, next_meta_obs,
                                          terminated, truncated)
                        system.meta.after_step(self.step, next_meta_obs, done)
                bar.update(1)
                if done:
                    self._train_returns.append(episode_return)
                    self.episode += 1
                    every = spec.train.trace_every_episodes
                    if every and self.episode % every == 0:
                        self.trace_episode()
                    if self.on_episode_start is not None:
                        self.on_episode_start(self.step)
                    obs, _ = env.reset(seed=spec.seed * 1_000_003 + self.episode)
                    system.reset_episode()
                    episode_return, episode_step = 0.0, 0
                    bar.set_postfix(ret=f"{self._train_returns[-1]:.0f}",
                                    success=f"{last_eval['success_rate']:.0%}" if last_eval else "-")
                else:
                    obs = next_obs
                if self.step % spec.evaluation.every == 0 or self.step == total_steps:
                    last_eval = self.evaluate()
                    bar.set_postfix(success=f"{last_eval['success_rate']:.0%}",
                                    ret=f"{last_eval['mean_return']:.0f}")
                    if bar.disable and self.progress:  # no terminal: one line per evaluation
                        print(f"{spec.name}: step {self.step:,}/{total_steps:,}: success "
                              f"{last_eval['success_rate']:.0%}, return "
                              f"{last_eval['mean_return']:.1f}", file=sys.stderr, flush=True)
                    self.stopped_early = self._stop_reached()
                # Periodic checkpoints fall on episode boundaries (the first at or after each
                # multiple of checkpoint_every), where a resumed run continues exactly.
                checkpoint_due |= self.step % spec.train.checkpoint_every == 0
                if (checkpoint_due and done) or self.step == total_steps or self.stopped_early:
                    self.save_checkpoint()
                    checkpoint_due = False
        except KeyboardInterrupt:
            self.save_checkpoint()
            raise TrainingInterrupted(self.step, self.run_dir) from None
        finally:
            self._sync_stacked()  # the models hold the final weights for whoever reads them
            bar.close()
            for s, handler in previous.items():
                signal.signal(s, handler)
            if self._tb is not None:
                self._tb.close()
        if self.stopped_early and self.progress:
            rule = spec.train.stop_when
            print(f"{spec.name}: stopped at step {self.step:,}: success ≥ "
                  f"{rule.success_rate:.0%} at {rule.consecutive} evaluations in a row "
                  "(train.stop_when)", file=sys.stderr, flush=True)
        return {"run_dir": str(self.run_dir), "steps": self.step, "episodes": self.episode,
                "stopped_early": self.stopped_early,
                "final_evaluation": {k: last_eval[k] for k in
                                     ("success_rate", "success_ci95", "mean_return")}
                if last_eval else None}


def _averages_are_current(learners) -> bool:
    """Whether every averaged actor holds its current actor's weights (at step 0, before any
    update): the same deterministic policy on the same episode seeds, so its evaluation would
    repeat the one just made, episode for episode."""
    for learner in learners:
        average, current = learner.averaged_actor.state_dict(), learner.model.actor.state_dict()
        if list(average) != list(current) or not all(th.equal(average[k], current[k])
                                                     for k in average):
            return False
    return True
