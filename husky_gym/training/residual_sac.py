"""``ResidualSAC``: SB3's SAC for a policy that is a residual on top of a working controller.

On the pushed narrow path (a residual on the thrust MPC) plain SAC wrecks the base controller
within the first few hundred gradient steps: the young critic's slope in the action (the
immediate reward of more forward thrust, with the fall it causes a hundred steps later not yet
bootstrapped back) is followed by Adam on every weight of the actor's mean head at once, and the
mean residual reaches +-0.5..0.8 of full scale in 4000 env steps even at a learning rate of
3e-5 (experiments/sac_ablation.py; the shipped PPO agent's mean |action| is 0.05-0.2). Three
changes, each off by default so ``ResidualSAC()`` is ``SAC()``:

* ``mean_init_gain``: the actor's mean head scaled by this at construction (SB3's default
  ``nn.Linear`` init gives mean |action| 0.07, max 0.25, and a deterministic success of 12-37 %
  against the zero action's 87 %); 0.01 starts the policy at the base controller.
* ``residual_l2``: a cost on the actor's squashed action, ``residual_l2 * mean|Q| *
  mean(a**2)`` added to the actor loss (TD3+BC's normalisation by the critic's scale): a trust
  region around the base controller (action 0) that the critic has to outbid.
* ``policy_delay``: the actor (and the entropy coefficient) updated every ``policy_delay``-th
  gradient step, the critics every step (TD3's delay).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

__all__ = ["ResidualSAC"]

_NEW_PARAMETERS = ("mean_init_gain", "residual_l2", "policy_delay")


class ResidualSAC(SAC):
    """SAC with ``mean_init_gain``, ``residual_l2`` and ``policy_delay``; see the module."""

    def __init__(self, *args: Any, mean_init_gain: float = 1.0, residual_l2: float = 0.0,
                 policy_delay: int = 1, **kwargs: Any) -> None:
        if residual_l2 < 0 or policy_delay < 1 or mean_init_gain < 0:
            raise ValueError("residual_l2 and mean_init_gain must be >= 0 and policy_delay "
                             f">= 1, got {residual_l2!r}, {mean_init_gain!r}, "
                             f"{policy_delay!r}")
        self.mean_init_gain = float(mean_init_gain)
        self.residual_l2 = float(residual_l2)
        self.policy_delay = int(policy_delay)
        super().__init__(*args, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        if self.mean_init_gain != 1.0:
            mu = self.actor.mu
            linear = mu[0] if isinstance(mu, th.nn.Sequential) else mu  # gSDE: Linear+Hardtanh
            with th.no_grad():
                linear.weight.mul_(self.mean_init_gain)
                linear.bias.zero_()

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SB3's ``SAC.train`` with the residual cost and the policy delay."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

        ent_coef_losses, ent_coefs, actor_losses, critic_losses, residuals = [], [], [], [], []
        for _ in range(gradient_steps):
            self._n_steps_trained = getattr(self, "_n_steps_trained", 0) + 1
            update_actor = self._n_steps_trained % self.policy_delay == 0
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()
            actions_pi, log_prob = self.actor.action_log_prob(data.observations)
            log_prob = log_prob.reshape(-1, 1)

            ent_coef_loss = None
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                ent_coef_loss = -(self.log_ent_coef
                                  * (log_prob + self.target_entropy).detach()).mean()
                ent_coef_losses.append(ent_coef_loss.item())
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())
            if update_actor and ent_coef_loss is not None:
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()

            with th.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(data.next_observations)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            current_q = self.critic(data.observations, data.actions)
            critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            if update_actor:
                q_pi = th.cat(self.critic(data.observations, actions_pi), dim=1)
                min_q_pi, _ = th.min(q_pi, dim=1, keepdim=True)
                actor_loss = (ent_coef * log_prob - min_q_pi).mean()
                residual = (actions_pi ** 2).mean()
                if self.residual_l2 > 0:
                    actor_loss = actor_loss + (self.residual_l2 * min_q_pi.abs().mean().detach()
                                               * residual)
                actor_losses.append(actor_loss.item())
                residuals.append(residual.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()

            if self._n_steps_trained % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(),
                              self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
            self.logger.record("train/mean_sq_action", np.mean(residuals))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_n_steps_trained"]


def _signature() -> Any:
    """SAC's constructor signature plus the three keywords (what hyperparameter checks read)."""
    import inspect

    sac = inspect.signature(SAC.__init__)
    params = [p for p in sac.parameters.values() if p.kind is not p.VAR_KEYWORD]
    defaults = {"mean_init_gain": 1.0, "residual_l2": 0.0, "policy_delay": 1}
    params += [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=defaults[name])
               for name in _NEW_PARAMETERS]
    return sac.replace(parameters=params)


ResidualSAC.__init__.__signature__ = _signature()  # type: ignore[attr-defined]
