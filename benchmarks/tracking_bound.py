"""The tracking error of ``robot.control: dynamic`` at the robot's limits, the figures behind
:data:`safeshield_env.robot.config.DYNAMIC_TRACKING`.

Episodes of the DrawLetter env without a human, ``--steps`` control steps each, alternate two
drivers from a seeded generator:

``bang``
    a new random vertex of the action box (every axis at +-a_max: full acceleration) every
    1-6 control steps, through the env's own saturation (speed limit, workspace box);
``stop``
    full acceleration in a random direction until the speed limit, then the shield's fail-safe
    stop (braking at ``a_brake`` along the velocity, :func:`~safeshield_env.robot.reach.stop.
    fail_safe_stop`), then rest, repeated.

Measured at every physics step (the env's own :class:`~safeshield_env.robot.tracking.
TrackingMonitor`): the largest distance of any link capsule's end from its place on the path
(m, task space, what the bound is on), the largest joint error ``max_i |q_i - q_ref,i|`` (rad),
and after
each commanded rest the time until the joints stay below the contact monitor's 1e-3 rad/s (the
settle time). The bound is ``--margin`` times the largest error seen. ``--pole`` and
``--substeps`` compare gains and physics rates; ``--stiff`` measures PyBullet's position motors
(stiff joint control: targets on the path, position gain 1, velocity gain 1) instead of the
computed-torque law.

The env's own online check is disabled here (huge bound) so that the error seen is not capped.
Last line: one JSON object per robot.

Also reported: ``saturated_fraction``, the share of physics steps on which the torque law
asked more than an effort limit (:attr:`~safeshield_env.sim.arm.Arm.saturations`; the arm then
gets the law's acceleration scaled into the limits; not counted under ``--stiff``).

The long run behind :data:`~safeshield_env.robot.config.DYNAMIC_TRACKING`, ``--episodes 100
--steps 600 --seed 1`` (pole 0.3, 4 substeps: 240 Hz, a_max 10 m/s^2, v_max 1 m/s, a_brake
10 m/s^2, joint_force 1):

==========================================  =========  =========  =========  ======  ======
reference of the torque loop, robot         link max   link p99   joint max  settle  satur.
                                            (m)        (m)        (rad)      (s)     (share)
==========================================  =========  =========  =========  ======  ======
path, jump in one physics step, Panda       0.0437     0.0022     0.225      0.0375  0.17 *
ramped (``reference_ramp``), Panda          0.0221     0.00145    0.097      0.0292  0.0105
ramped, stop on the path, Panda             0.0221     0.00145    0.097      0.0250  0.0105
ramped, stop from the arm's state (chosen)  0.0221     0.00145    0.097      0.0125  0.0105
path, jump in one physics step, iiwa        0.0015     0.0012     0.008      0.033   0.031 *
ramped (``reference_ramp``), iiwa           0.0015     0.00133    0.0068     0.0292  0
ramped, stop on the path, iiwa              0.0015     0.00133    0.0068     0.0083  0
ramped, stop from the arm's state (chosen)  0.0015     0.00133    0.0068     0       0
==========================================  =========  =========  =========  ======  ======

"Stop from the arm's state": on the last step of a stop (the commanded velocity reaches 0 at
its end) the reference runs from the arm's measured state to the path's end at rest at the
step's end (``SimRobot._stop_at_end``), and on the first resting step, wherever the arm still
moves, from its measured state to the rest point after as few physics steps as the effort
limits allow (``SimRobot._stop``, again on the next resting step while it moves): the feedback
has no error left to decay, so the arm is still when its path rests. Measured before the
change, the Panda's settle was the reference's own stop (``m - 1`` of its 2-4 physics steps;
the residual error under pole 0.3 was gone within the step, so a lower pole in the rest phase
would not shorten it); now its settle is 0 except where its torque falls short (the worst:
a one-step full-acceleration burst stopped by the workspace box at 0.8 rad/s joint speed, 3
physics steps). The link error is unchanged to the digits shown (the stop's own deviation is
below the ramp's).

(* over the first 12 episodes.) "Stop on the path": where the path comes to rest, the
reference stops on it after as few physics steps as its torque allows (``SimRobot._stop``),
not along the ramp, which kept it moving for two control steps after every stop (the settle
time; the iiwa's is now 2 physics steps; the Panda's stops need 2-4 and it settles in up to
0.025 s, not analysed further). Before, each control step's velocity change was made over its
first physics step (4 times the path's own average acceleration) and the velocity term of the
law asked for it once more (``Kd (v_new - qdot)`` on top of the feed-forward): up to 23 times
the Panda's 87 N m shoulder limit, 52% of first physics steps saturated; gravity and the
velocity terms ``h(q, qdot)`` need at most 0.42 of the limits, and the path's average
acceleration over a whole control step up to 1.2 times them (0.2% of steps). The ramped
reference (:func:`~safeshield_env.sim.robot.reference_ramp`) removes the first two; the
Panda's remaining 1% is the third, the path itself asking more than the arm can do (raised,
folding poses near the workspace's corners, shoulder and elbow accelerating together), which
sets its maximum (22 mm; p99 1.5 mm). The iiwa never saturates now; its error is the ramp's own
deviation from the path (about ``h |dv|``). A limit on the path's joint acceleration in the
shared controller (which the shield must predict) is what would bring the Panda's down: a
naive stateful one on the executed path alone (measurement only, not verified: the velocity
change of a control step scaled so that ``M dv/dt + h`` uses at most half of the torque
headroom) gave 3.8 mm over 30 episodes, but 10.5 mm at 0.4 of the headroom and diverged at 0.3
(the commanded EE runs away from an arm that is held back): it needs the command, and so the
shield's plans, to respect it.

Short runs (4 episodes x 300 steps, seed 0; link error max m / settle s), ramped reference
stopping on the path:

==================================================  ===============  ===============
law, physics rate                                   Panda            iiwa
==================================================  ===============  ===============
computed torque, pole 0.5, 240 Hz                   0.0035 / 0.0125  0.0014 / 0.0042
computed torque, pole 0.3, 240 Hz (chosen)          0.0035 / 0.0125  0.0014 / 0.0042
computed torque, pole 0 (deadbeat), 240 Hz          0.0035 / 0.0125  0.0014 / 0.0042
computed torque, pole 0.3, 480 Hz                   0.0044 / 0.0146  0.0017 / 0.0063
stiff joint control (motors), 240 Hz                0.0182 / 0.154   0.0049 / 0.050
==================================================  ===============  ===============

(the motors get the same reference).

and before it (the velocity change in one physics step):

==================================================  ===============  ===============
law, physics rate                                   Panda            iiwa
==================================================  ===============  ===============
computed torque, w = 120 rad/s, 240 Hz (earlier)    0.0064 / 0.10    0.0019 / 0.075
computed torque, pole 0.5, 240 Hz                   0.0064 / 0.058   0.0013 / 0.050
computed torque, pole 0.3, 240 Hz (chosen)          0.0063 / 0.037   0.0014 / 0.033
computed torque, pole 0 (deadbeat), 240 Hz          0.0060 / 0.013   0.0014 / 0.008
computed torque, pole 0.3, 480 Hz                   0.0073 / 0.019   0.0008 / 0.017
stiff joint control (motors), 240 Hz                0.0116 / 0.108   0.0044 / 0.042
==================================================  ===============  ===============

The w = 120 row is the earlier law's, measured before the gains were replaced (its law can
not be set from ``--pole``). The pole is the discrete one per physics step
(:data:`~safeshield_env.sim.arm.TRACKING_POLE`). With the ramped reference the error and the
settle time no longer depend on it (the arm tracks a reference it can follow: the settle time
is the reference's own stop); before, the settle time was the law's recovery from the jump and
fell with the pole. Deadbeat tolerates
the least model error (the roots leave the unit circle once the true acceleration per unit
torque is 1.33 times the model's; pole 0.3: 1.73; w = 120: 1.78), so 0.3 stays.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.robot.command import ExactInput
from safeshield_env.robot.reach.stop import fail_safe_stop
from safeshield_env.sim.arm import TRACKING_POLE, tracking_gains
from safeshield_env.sim.robot import MOVING_JOINT_SPEED

try:
    import _timing
except ImportError:  # run as a module from the repo root
    from benchmarks import _timing


class _Recorder:
    """Wraps the env's tracking check to record the settle times; errors are the monitor's."""

    def __init__(self, env: DrawLetterEnv):
        self.settle_max = 0.0
        self.link: list[float] = []
        self.joint: list[float] = []
        self._rest_for = 0.0
        mon = env.tracking
        self._mon = mon
        check_ = mon.check

        def check(q_ref, q, qdot, rest, h):
            if rest:
                self._rest_for += h
                if float(np.max(np.abs(qdot))) > MOVING_JOINT_SPEED:
                    self.settle_max = max(self.settle_max, self._rest_for)
            else:
                self._rest_for = 0.0
            return check_(q_ref, q, qdot, rest, h)

        mon.check = check

    def after_step(self) -> None:
        self.link.append(self._mon.step_error)
        self.joint.append(self._mon.step_joint_error)


def _stiff(env: DrawLetterEnv) -> None:
    """Replace the computed-torque law with PyBullet's position motors (stiff joint control)."""
    arm, phys = env.arm, env.arm.physics
    h = env.dt / env.cfg.robot.substeps

    def track(q_ref, qdot_ref, qddot_ref):
        target = np.asarray(q_ref) + np.asarray(qdot_ref) * h
        n = len(arm.joints)
        phys.position_control(
            arm.physics_body, arm.joints, target, qdot_ref, arm.max_torque.tolist(), [1.0] * n
        )

    arm.track = track


def run(robot: str, episodes: int, steps: int, seed: int, args: argparse.Namespace) -> dict:
    env = DrawLetterEnv(
        human_motion=None,
        robot={
            "name": robot,
            "control": "dynamic",
            "substeps": args.substeps,
            "tracking_bound": 1e3,
            "settle_time": 1e3,
        },
        terminate_on_collision=False,
    )
    if args.pole is not None:
        env.arm.kp, env.arm.kd = tracking_gains(env.dt / args.substeps, args.pole)
    if args.stiff:
        _stiff(env)
    rec = _Recorder(env)
    rng = np.random.default_rng(seed)
    r = env.cfg.robot
    t0 = time.perf_counter()
    worst = (0.0, -1, -1)  # (link error, episode, control step)
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        n0 = len(rec.link)
        driver = "bang" if ep % 2 == 0 else "stop"
        t = 0
        while t < steps:
            if driver == "bang":
                a = rng.choice([-1.0, 1.0], size=3)
                for _ in range(int(rng.integers(1, 7))):
                    env.step(a)
                    rec.after_step()
                    t += 1
            else:
                d = rng.normal(size=3)
                d /= np.linalg.norm(d)
                a = d / np.max(np.abs(d))  # full acceleration along d (one axis at a_max)
                for _ in range(int(rng.integers(4, 12))):
                    env.step(a)
                    rec.after_step()
                    t += 1
                _, v = env.plan_state()
                for u in fail_safe_stop(v, r.a_brake, env.dt):
                    env.step(ExactInput.of(u, r.a_max))
                    rec.after_step()
                    t += 1
                for _ in range(12):  # at rest: the settle
                    env.step(np.zeros(3))
                    rec.after_step()
                    t += 1
        k = int(np.argmax(rec.link[n0:]))
        if rec.link[n0 + k] > worst[0]:
            worst = (rec.link[n0 + k], ep, k)
    wall = time.perf_counter() - t0
    physics_steps = int(len(rec.link)) * args.substeps
    link, joint = np.asarray(rec.link), np.asarray(rec.joint)
    saturations = env.arm.saturations
    env.close()
    return {
        "episodes": episodes,
        "control_steps": int(link.size),
        "link_error_max_m": float(link.max()),
        "link_error_p99_m": float(np.percentile(link, 99)),
        "joint_error_max_rad": float(joint.max()),
        "joint_error_p99_rad": float(np.percentile(joint, 99)),
        "settle_time_max_s": rec.settle_max,
        # physics steps whose torque law exceeded an effort limit (scaled into them)
        "saturated_fraction": saturations / physics_steps,
        "worst": {"link_error_m": worst[0], "episode": worst[1], "step": worst[2]},
        "bound_m": args.margin * float(link.max()),
        "settle_bound_s": args.margin * rec.settle_max,
        "wall_s": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--robots", nargs="+", default=["panda", "iiwa"])
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--steps", type=int, default=600, help="control steps per episode (60 Hz)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--substeps", type=int, default=4)
    ap.add_argument(
        "--pole", type=float, default=None, help="computed-torque pole (default TRACKING_POLE)"
    )
    ap.add_argument("--stiff", action="store_true", help="position motors instead")
    ap.add_argument("--margin", type=float, default=1.5)
    args = ap.parse_args()
    out = {name: run(name, args.episodes, args.steps, args.seed, args) for name in args.robots}
    out["config"] = {
        "substeps": args.substeps,
        "pole": TRACKING_POLE if args.pole is None else args.pole,
        "stiff": args.stiff,
        "margin": args.margin,
    }
    _timing.emit(out)


if __name__ == "__main__":
    main()
