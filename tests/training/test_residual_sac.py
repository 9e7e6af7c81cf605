"""ResidualSAC: its keywords, the mean head's initial scale, the residual cost and the delay."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import torch

from husky_gym.training.residual_sac import ResidualSAC


def _model(**kwargs):
    return ResidualSAC("MlpPolicy", "Pendulum-v1", seed=0, learning_starts=0, batch_size=32,
                       buffer_size=1000, policy_kwargs=dict(net_arch=[16, 16]), **kwargs)


def test_signature_lists_sac_keywords_and_new_ones():
    names = inspect.signature(ResidualSAC.__init__).parameters
    for name in ("learning_rate", "use_sde", "gamma", "mean_init_gain", "residual_l2",
                 "policy_delay"):
        assert name in names


@pytest.mark.parametrize("use_sde", [False, True])
def test_mean_init_gain_shrinks_the_mean_head(use_sde):
    plain = _model(use_sde=use_sde)
    small = _model(use_sde=use_sde, mean_init_gain=0.01)
    obs = torch.zeros((4, 3)) + torch.arange(4.0).reshape(4, 1)
    with torch.no_grad():
        a_plain = plain.actor(obs, deterministic=True).abs().max().item()
        a_small = small.actor(obs, deterministic=True).abs().max().item()
    assert a_small < 0.05 * max(a_plain, 1e-3) + 1e-4


def test_defaults_train_like_sac():
    model = _model()
    model.learn(200)
    assert model._n_updates > 0


def test_policy_delay_updates_the_actor_less_often():
    model = _model(policy_delay=4, residual_l2=1.0)
    model.learn(100)
    model._n_steps_trained = 0
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.train(gradient_steps=3, batch_size=32)  # gradient steps 1..3: critics only
    assert all(torch.equal(b, a) for b, a in zip(before, model.actor.parameters()))
    model.train(gradient_steps=1, batch_size=32)  # the 4th: the actor moves
    assert not all(torch.equal(b, a) for b, a in zip(before, model.actor.parameters()))


def test_residual_cost_keeps_actions_small():
    free = _model(mean_init_gain=0.01)
    held = _model(mean_init_gain=0.01, residual_l2=100.0)
    for m in (free, held):
        m.learn(600)
    obs = np.random.default_rng(0).normal(size=(64, 3)).astype(np.float32)
    size = [np.abs(m.predict(obs, deterministic=True)[0]).mean() for m in (free, held)]
    assert size[1] < size[0]


def test_bad_keywords_are_refused():
    with pytest.raises(ValueError):
        _model(policy_delay=0)
    with pytest.raises(ValueError):
        _model(residual_l2=-1.0)
