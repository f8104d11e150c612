"""The robot's reach over a short-term plan, in one place (sara-shield's ``robot_reach``): the
fail-safe stop and the Prop. 1 capsules of the EE (``safeshield_env.robot.reach.stop``),
the joints the controller reaches along a plan (``safeshield_env.robot.reach.predict``),
and sound enclosures of every link's swept volume between two joint states
(``safeshield_env.robot.reach.swept``). Pure numpy and numba, no PyBullet."""
