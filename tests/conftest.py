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
