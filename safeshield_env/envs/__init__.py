"""The environments (see :mod:`safeshield_env.envs.draw_letter`)."""
