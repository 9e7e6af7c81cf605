"""SBX's SAC, TQC and CrossQ (JAX) with ``ResidualSAC``'s options for a residual policy.

``train.py --backend sbx --algo sac|tqc|crossq`` trains these (the ``jax`` extra, SBX). Each
class is its SBX algorithm with the options that make SAC learn the pushed narrow path on top
of the thrust MPC (husky_gym/training/residual_sac.py explains why; the docs' Results page has
the ablation). All are off by default, so ``ResidualSACJax()`` is SBX's ``SAC()``:

* ``residual_l2``: ``residual_l2 * mean|Q| * mean(a**2)`` added to the actor loss (the critic's
  scale held constant), a trust region around the base controller's action 0.
* ``mean_init_gain``: the actor's mean head scaled by this at construction, and its bias set
  to 0; 0.01 starts the policy at the base controller.
* ``log_std_init``: the bias of the actor's log-std head at construction (SBX's policies take
  the keyword for SB3's gSDE and ignore it; SBX has no gSDE): with its kernel scaled by
  ``mean_init_gain`` too, every action starts with noise ``exp(log_std_init)`` of full scale,
  where SBX's default initialisation gives about ``exp(0)``, full-scale noise that throws the
  robot off the beam.

SBX's own ``policy_delay`` (actor and entropy updated every n-th gradient step) is kept. The
actor loss is written here for each algorithm's critics (SAC: the smaller of two Q values,
TQC: the mean of the kept quantiles, CrossQ: the smaller Q of the batch-normalised critics in
evaluation mode); the critic updates are SBX's.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import flax
import jax
import jax.numpy as jnp
from sbx import SAC, TQC, CrossQ

__all__ = ["ResidualCrossQJax", "ResidualSACJax", "ResidualTQCJax", "SBX_CLASSES"]


class _ActorTargets(NamedTuple):
    """What SBX hands its jitted actor update as ``target_entropy``: the entropy target and
    the residual cost's weight, so the weight is an argument of the compiled update (changing
    it does not recompile, and two models with different weights share one compilation)."""

    entropy: Any
    residual_l2: Any


def _actor_step(actor_state: Any, ent_coef_state: Any, observations: jax.Array,
                residual_l2: Any, key: jax.Array, q_value: Any,
                batch_stats: bool = False) -> tuple[Any, jax.Array, jax.Array, jax.Array]:
    """One gradient step of the actor: (new state, loss, entropy estimate, key).

    ``q_value(observations, actions, key)`` is the algorithm's (batch, 1) estimate of the
    action's value, differentiated through the actions only."""
    key, q_key, noise_key = jax.random.split(key, 3)

    def loss(params: flax.core.FrozenDict) -> tuple[jax.Array, tuple[jax.Array, Any]]:
        if batch_stats:
            dist, updates = actor_state.apply_fn(
                {"params": params, "batch_stats": actor_state.batch_stats}, observations,
                mutable=["batch_stats"], train=True)
        else:
            dist, updates = actor_state.apply_fn(params, observations), None
        actions = dist.sample(seed=noise_key)
        log_prob = dist.log_prob(actions).reshape(-1, 1)
        q = q_value(observations, actions, q_key)
        ent_coef = ent_coef_state.apply_fn({"params": ent_coef_state.params})
        value = (ent_coef * log_prob - q).mean()
        cost = residual_l2 * jax.lax.stop_gradient(jnp.abs(q).mean()) * jnp.mean(actions ** 2)
        return value + cost, (-log_prob.mean(), updates)

    (loss_value, (entropy, updates)), grads = jax.value_and_grad(loss, has_aux=True)(
        actor_state.params)
    actor_state = actor_state.apply_gradients(grads=grads)
    if batch_stats:
        actor_state = actor_state.replace(batch_stats=updates["batch_stats"])
    return actor_state, loss_value, entropy, key


class _ResidualOptions:
    """The options' checks, the initialisation and the ``target_entropy`` hand-over."""

    def __init__(self, *args: Any, mean_init_gain: float = 1.0, residual_l2: float = 0.0,
                 **kwargs: Any) -> None:
        for name, value in (("mean_init_gain", mean_init_gain), ("residual_l2", residual_l2)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not value >= 0 or value == float("inf"):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.mean_init_gain = float(mean_init_gain)
        self.residual_l2 = float(residual_l2)
        super().__init__(*args, **kwargs)

    def _setup_model(self) -> None:
        if isinstance(self.target_entropy, (tuple, list)):  # loading: saved as a list
            self.target_entropy = self.target_entropy[0]
        building = getattr(self, "policy", None) is None
        super()._setup_model()
        if building:
            self._initialise_actor()
        self.target_entropy = _ActorTargets(float(self.target_entropy), self.residual_l2)

    def _initialise_actor(self) -> None:
        """``mean_init_gain`` and ``log_std_init`` on the freshly built actor's two heads
        (its last two Dense layers: the mean, then the log-std)."""
        log_std_init = self.policy_kwargs.get("log_std_init")
        if self.mean_init_gain == 1.0 and log_std_init is None:
            return
        state = self.policy.actor_state
        nested = "params" in state.params
        params = flax.core.unfreeze(state.params["params"] if nested else state.params)
        dense = sorted((name for name in params if name.startswith("Dense_")),
                       key=lambda name: int(name.split("_")[1]))
        mean, log_std = params[dense[-2]], params[dense[-1]]
        if self.mean_init_gain != 1.0:
            mean["kernel"] = mean["kernel"] * self.mean_init_gain
            mean["bias"] = jnp.zeros_like(mean["bias"])
        if log_std_init is not None:
            log_std["kernel"] = log_std["kernel"] * self.mean_init_gain
            log_std["bias"] = jnp.full_like(log_std["bias"], float(log_std_init))
        self.policy.actor_state = state.replace(params={"params": params} if nested else params)

    @classmethod
    def _actor_and_temperature(cls, actor_state: Any, ent_coef_state: Any,
                               observations: jax.Array, targets: _ActorTargets, key: jax.Array,
                               q_value: Any, batch_stats: bool = False) -> tuple:
        """The actor's step with the residual cost, then SBX's entropy-coefficient step:
        (actor state, entropy-coefficient state, actor loss, its loss, key)."""
        actor_state, loss, entropy, key = _actor_step(
            actor_state, ent_coef_state, observations, targets.residual_l2, key, q_value,
            batch_stats)
        ent_coef_state, ent_loss = cls.update_temperature(targets.entropy, ent_coef_state,
                                                          entropy)
        return actor_state, ent_coef_state, loss, ent_loss, key


class _OneCriticState(_ResidualOptions):
    """The actor update of an algorithm whose critics share one train state (SAC, CrossQ):
    ``_q_value`` is the (batch, 1) value of the actions it differentiates through."""

    _BATCH_STATS = False  # whether the actor carries batch-normalisation statistics

    @staticmethod
    def _q_value(qf_state: Any, obs: jax.Array, actions: jax.Array,
                 key: jax.Array) -> jax.Array:
        raise NotImplementedError

    @classmethod
    def update_actor_and_temperature(cls, actor_state: Any, qf_state: Any,
                                     ent_coef_state: Any, observations: jax.Array,
                                     targets: _ActorTargets, key: jax.Array) -> tuple:
        def q_value(obs: jax.Array, actions: jax.Array, key: jax.Array) -> jax.Array:
            return cls._q_value(qf_state, obs, actions, key)

        actor_state, ent_coef_state, loss, ent_loss, key = cls._actor_and_temperature(
            actor_state, ent_coef_state, observations, targets, key, q_value, cls._BATCH_STATS)
        return actor_state, qf_state, ent_coef_state, loss, ent_loss, key


class ResidualSACJax(_OneCriticState, SAC):
    """SBX's SAC with ``residual_l2``, ``mean_init_gain`` and ``log_std_init``."""

    @staticmethod
    def _q_value(qf_state: Any, obs: jax.Array, actions: jax.Array,
                 key: jax.Array) -> jax.Array:
        q = qf_state.apply_fn(qf_state.params, obs, actions, rngs={"dropout": key})
        return jnp.min(q, axis=0)


class ResidualCrossQJax(_OneCriticState, CrossQ):
    """SBX's CrossQ with ``residual_l2``, ``mean_init_gain`` and ``log_std_init``."""

    _BATCH_STATS = True

    @staticmethod
    def _q_value(qf_state: Any, obs: jax.Array, actions: jax.Array,
                 key: jax.Array) -> jax.Array:
        q = qf_state.apply_fn({"params": qf_state.params, "batch_stats": qf_state.batch_stats},
                              obs, actions, rngs={"dropout": key}, train=False)
        return jnp.min(q, axis=0)


class ResidualTQCJax(_ResidualOptions, TQC):
    """SBX's TQC with ``residual_l2``, ``mean_init_gain`` and ``log_std_init``."""

    @classmethod
    def update_actor_and_temperature(cls, actor_state: Any, qf1_state: Any, qf2_state: Any,
                                     ent_coef_state: Any, observations: jax.Array,
                                     targets: _ActorTargets, key: jax.Array) -> tuple:
        def q_value(obs: jax.Array, actions: jax.Array, key: jax.Array) -> jax.Array:
            key1, key2 = jax.random.split(key)
            quantiles = jnp.concatenate([
                state.apply_fn(state.params, obs, actions, rngs={"dropout": k})
                for state, k in ((qf1_state, key1), (qf2_state, key2))], axis=1)
            return quantiles.mean(axis=1, keepdims=True)

        actor_state, ent_coef_state, loss, ent_loss, key = cls._actor_and_temperature(
            actor_state, ent_coef_state, observations, targets, key, q_value)
        return actor_state, (qf1_state, qf2_state), ent_coef_state, loss, ent_loss, key


SBX_CLASSES = {"sac": ResidualSACJax, "tqc": ResidualTQCJax, "crossq": ResidualCrossQJax}


def _with_signature(cls: type, base: type) -> None:
    """``cls.__init__`` with the SBX constructor's signature plus the two keywords (what the
    hyperparameter checks read)."""
    import inspect

    signature = inspect.signature(base.__init__)
    params = [p for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
    own = inspect.signature(_ResidualOptions.__init__).parameters.values()
    params += [p for p in own if p.kind is p.KEYWORD_ONLY]

    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        _ResidualOptions.__init__(self, *args, **kwargs)

    __init__.__signature__ = signature.replace(parameters=params)  # type: ignore[attr-defined]
    __init__.__doc__ = cls.__doc__
    cls.__init__ = __init__  # type: ignore[method-assign]


for _cls, _base in ((ResidualSACJax, SAC), (ResidualTQCJax, TQC), (ResidualCrossQJax, CrossQ)):
    _with_signature(_cls, _base)
