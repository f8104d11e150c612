"""Agents for safeshield_env: HSMM + MPC nominal policy, RL baselines, experiment runners."""
