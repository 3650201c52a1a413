"""Shared fixtures. Everything here builds real MuJoCo and Pinocchio models; nothing is mocked."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


@pytest.fixture
def paper_env():
    from modbot.envs import make_env

    env = make_env("paper")
    yield env
    env.close()


@pytest.fixture
def default_env():
    from modbot.envs import make_env

    env = make_env("default")
    yield env
    env.close()


@pytest.fixture(scope="module")
def reach_run_200_steps(tmp_path_factory) -> Path:
    """A real run folder: two SAC agents trained 200 steps on reach, one checkpoint (each test
    module that asks gets its own, so that none sees another's damage)."""
    from modbot.spec.base import SCENARIOS_DIR
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import Trainer

    out = tmp_path_factory.mktemp("reach-run") / "run"
    spec, _ = load_experiment_spec(str(SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"),
                                   {"train": {"steps": 200, "checkpoint_every": 200},
                                    "evaluation": {"every": 200, "episodes": 1}})
    Trainer(spec, out, progress=False).train(200)
    return out
