"""Virtual humans: bodies sized from anthropometry, their skeleton and limits, their IK,
walking, and their actions inside a :class:`~handhold.sim.Simulation`.

- :mod:`handhold.human.body`: :class:`Human` (presets, segment lengths, VRM joint names,
  joint limits, forward kinematics).
- :mod:`handhold.human.ik`: the arm solver (Rust core) and the two-bone legs.
- :mod:`handhold.human.walk`: the floor path planner and the gait.
- :mod:`handhold.human.agent`: :class:`SimHuman`, a human in a simulation, and its actions.
- :mod:`handhold.human.stepper`: one simulation step of every human, limbs in batches.
"""

from handhold.human.body import PRESETS, Human, Pose, joint_angles, limit_violations

__all__ = ["PRESETS", "Human", "Pose", "joint_angles", "limit_violations"]
