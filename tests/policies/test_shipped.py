"""Agents shipped inside the package: each loads by name and acts on the env it was trained on."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import husky_gym  # noqa: F401
from husky_gym import policies
from husky_gym.evaluation import run_episode
from husky_gym.runs import shipped_agents, training_env_kwargs

AGENTS = sorted(shipped_agents())


def _env_id(name: str) -> str:
    import yaml

    return yaml.safe_load((shipped_agents()[name] / "args.yml").read_text())["env"]


def test_the_package_ships_agents_with_their_model_cards() -> None:
    assert AGENTS, "no shipped agent found under husky_gym/agents"
    for name in AGENTS:
        folder = shipped_agents()[name]
        for f in ("model.zip", "vecnormalize.pkl", "config.yml", "args.yml", "README.md",
                  "learning_curve.png"):
            assert (folder / f).is_file(), f"{name} lacks {f}"


@pytest.mark.parametrize("name", AGENTS)
def test_shipped_agent_loads_by_name_and_acts(name: str) -> None:
    env = gym.make(_env_id(name), **training_env_kwargs(name))
    agent = policies.make(name, env)
    obs, info = env.reset(seed=0)
    agent.reset(0)
    for _ in range(50):
        action = agent.act(obs, info)
        assert env.action_space.contains(action)
        obs, _, terminated, _, info = env.step(action)
        assert np.isfinite(obs).all()
        if terminated:
            break


@pytest.mark.slow
@pytest.mark.parametrize("name", AGENTS)
def test_shipped_agent_succeeds_on_ten_seeded_episodes(name: str) -> None:
    """On its env as benchmarked: the training kwargs with domain randomisation off."""
    nominal = {k: (1.0, 1.0) for k in ("friction_range", "trunk_mass_range",
                                       "thrust_gain_range", "beam_width_range")}
    env = gym.make(_env_id(name), **{**training_env_kwargs(name), **nominal})
    agent = policies.make(name, env)
    failures = []
    for seed in range(10):
        episode, _ = run_episode(env, agent, seed)
        if not episode.success:
            failures.append((seed, episode.failure))
    assert not failures, f"{name} failed on {failures}"


@pytest.mark.parametrize("name", AGENTS)
def test_shipped_agent_exports_to_torchscript_with_the_same_actions(name: str, tmp_path) -> None:
    import torch

    from husky_gym.policies.export import export

    path = export(name, tmp_path / "actor.pt", verify=False)
    module = torch.jit.load(str(path))
    env = gym.make(_env_id(name), **training_env_kwargs(name))
    agent = policies.make(name, env)
    obs, info = env.reset(seed=1)
    for _ in range(40):
        expected = agent.act(obs, info)
        with torch.no_grad():
            got = module(torch.as_tensor(obs[None])).numpy()[0]
        np.testing.assert_allclose(got, expected, atol=1e-5)
        obs, _, terminated, _, info = env.step(expected)
        if terminated:
            break
