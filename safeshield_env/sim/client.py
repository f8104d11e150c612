"""A PyBullet connection whose functions are bound to it once.

``pybullet_utils.bullet_client.BulletClient`` builds a ``functools.partial`` on *every* attribute
access (with an ``inspect`` call); on the env's hot path that costs more than the physics step.
"""

from __future__ import annotations

import functools
import inspect

import pybullet


class Client:
    """PyBullet functions with ``physicsClientId`` bound; constants pass through.

    Parameters
    ----------
    mode : int
        ``pybullet.DIRECT`` (headless) or ``pybullet.GUI``.
    """

    def __init__(self, mode: int = pybullet.DIRECT):
        self.id = pybullet.connect(mode)
        if self.id < 0:
            raise RuntimeError("could not connect to the PyBullet physics server")
        for name, fn in inspect.getmembers(pybullet, inspect.isbuiltin):
            if name not in ("connect",):
                setattr(self, name, functools.partial(fn, physicsClientId=self.id))

    def __getattr__(self, name: str):
        return getattr(pybullet, name)  # constants such as GEOM_CAPSULE, POSITION_CONTROL

    def disconnect(self) -> None:
        """Close the connection (idempotent)."""
        if self.id >= 0:
            try:
                pybullet.disconnect(physicsClientId=self.id)
            except pybullet.error:  # server already gone
                pass
            self.id = -1
