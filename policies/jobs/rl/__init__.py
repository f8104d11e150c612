"""The RL jobs: stable-baselines3 PPO, SAC, TD3 and PPO-Lagrangian on the env of the train
config's ``env.env_id`` (``SafeShield/DrawLetter-v1`` in the shipped configs but the two that
reproduce the shipped v0 agents; a config without it is v0), with and without the shield
(``safeshield train`` / ``evaluate`` / ``sweep``). What the learners are built from
(PPO-Lagrangian, the executed-action replay buffer, the training env wrappers)
is in ``policies.learners``.

Modules (import them directly; this package imports nothing heavy, so the CLI starts fast):

- ``policies.jobs.rl.hyperparams``: rl_zoo3-format hyperparameters -> SB3 keyword arguments;
- ``policies.jobs.rl.config``: ``policies.jobs.rl.config.TrainConfig``, read from
  ``configs/train/<algo>.yaml``;
- ``policies.jobs.rl.callbacks``: training figures, periodic evaluation, checkpointing;
- ``policies.jobs.rl.checkpoints``: model files, checkpoints, loading a trained model;
- ``policies.jobs.rl.train``: ``policies.jobs.rl.train.train`` (and the training
  VecEnv, ``policies.jobs.rl.train.make_vec_env``);
- ``policies.jobs.rl.evaluate``: [`evaluate`][policies.jobs.rl.evaluate.evaluate];
- ``policies.jobs.rl.sweep``: ``safeshield sweep`` (seeds x configs, Ray optional);
- ``policies.jobs.rl.curves``: learning curves of run folders;
- ``policies.jobs.rl.zoo_conf``: the configs as rl_zoo3 ``--conf-file``.

How the shield meets learning
-----------------------------
The shield ([`safeshield_env.shield.ShieldWrapper`][]) wraps the env, so for the agent it is
part of the dynamics: the agent *proposes* an action, the shield executes it when it can verify
it and otherwise the next input of its earlier-verified fail-safe stop, and the agent sees the
observation and reward that followed. By default every algorithm learns from its own proposed
action: the transition ``(obs, proposed, reward, next_obs)`` is what the shielded env did with
that proposal, and PPO's likelihood-ratio update stays exact for the action it sampled. (The
shielded env is only nearly Markov in the observation: the progress of a running stop is visible
only as the ``shield_active`` slot, 1.0 while a stop runs, in v0; the ``-v1`` ids add the
fail-safe steps left and the commanded EE state.) ``shield.intervention_penalty`` (default 0, so
shielded and unshielded runs share one reward) subtracts a penalty per second of substituted
steps, teaching the agent to propose what the shield accepts.

For the off-policy algorithms (SAC, TD3) ``shield.store_executed_action: true`` stores the action
the shield actually executed in the replay buffer instead
(``policies.learners.buffers.ExecutedActionReplayBuffer``, rescaled to [-1, 1] as SB3
stores its own actions). The critic then learns the value of the action that really produced each
transition; the actor is still trained through the critic on its own proposals. Steps without an
intervention are stored unchanged. PPO refuses the option: its update needs the log-probability
of the action it sampled.

Ctrl-C saves a checkpoint before exiting; ``--resume`` continues from the latest checkpoint
(model, replay buffer, VecNormalize statistics, training figures) with
``reset_num_timesteps=False`` up to the same total (PPO rounds up to a whole rollout).

A run folder (``--out``, default ``runs/<algo>_<shield|noshield>_s<seed>``) holds ``config.yaml``
(the effective config; ``--resume`` reads it), ``final_model.zip`` and ``best_model.zip`` (best
periodic evaluation) with ``*_vecnormalize.pkl`` beside them, ``checkpoints/`` (model, VecNormalize
statistics, replay buffer, training figures), ``monitor/`` (per-episode CSVs with success,
contacts while moving, interventions, stops), ``logs/progress_*.csv``, ``tb/`` (TensorBoard:
``shield/*``, ``safety/*``, ``eval/*``), ``evaluations.json`` and ``train_summary.json``.

rl_zoo3
-------
The configs ``configs/train/<algo>.yaml`` keep the hyperparameters in rl-baselines3-zoo's format
under the ``SafeShield/DrawLetter-v0`` key (safeshield's own ``env``/``shield``/``train``
sections are ignored by the zoo); ``policies.jobs.rl.zoo_conf`` writes one resolved, with
the block also under its ``env.env_id``, as the zoo's ``--conf-file``; importing
``safeshield_env`` registers the ids::

    python -m policies.jobs.rl.zoo_conf ppo runs/ppo_zoo.yaml
    python -m rl_zoo3.train --algo ppo --env SafeShield/DrawLetter-v1 \\
        --gym-packages safeshield_env --conf-file runs/ppo_zoo.yaml
    # shielded: --env SafeShield/DrawLetterShielded-v1 [--env-kwargs shield:"{'config':'paper'}"]
    # env options: --env-kwargs letter:"'S'" (the zoo does not read the env: section)

Without ``--conf-file`` the zoo stops with "Hyperparameters not found" (it has none for these
ids). ``store_executed_action`` and the shield figures in TensorBoard are ``safeshield train``'s
only. ``safeshield evaluate --model`` also loads a zoo model, with the zoo's ``vecnormalize.pkl``
and the env kwargs of its ``args.yml``. rl_zoo3 itself is not a dependency: see
``policies.jobs.rl.hyperparams`` for why the few conversions it would do are done here.
"""

#: Algorithms of ``--algo`` (the SB3 class of each is ``stable_baselines3.<NAME>``).
#: ``ppolag`` is ``policies.learners.ppo_lagrangian.PPOLagrangian`` (PPO constrained on a
#: cost).
ALGO_NAMES: tuple[str, ...] = ("ppo", "sac", "td3", "ppolag")


#: The extra that brings torch, stable-baselines3 and tensorboard.
RL_EXTRA = "rl"


def require_rl(what: str) -> None:
    """Raise a [`SafeShieldError`][safeshield_env.errors.SafeShieldError] saying how to install the
    ``rl`` extra when torch or stable-baselines3 cannot be imported (``pip install safeshield-hrc``
    alone runs the env, the shield and HSMM-MPC, not the RL jobs).

    Parameters
    ----------
    what : str
        The job that needs them, for the message (``"train"``).
    """
    import importlib

    from safeshield_env.errors import SafeShieldError

    missing = []
    for module in ("torch", "stable_baselines3"):
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise SafeShieldError(
            f"{what} needs {' and '.join(missing)}, which are in the '{RL_EXTRA}' extra: "
            f"pip install 'safeshield-hrc[{RL_EXTRA}]' (CPU torch first: pip install torch==2.13.0 "
            "--index-url https://download.pytorch.org/whl/cpu)"
        )
