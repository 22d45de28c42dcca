"""A human's skeleton motion as BVH, for motion tools (Blender, MotionBuilder, mocap kits).

The hierarchy is the body's joints (VRM names, no fingers) with ``OFFSET`` in centimetres
(BVH's usual unit) and the T-pose as rest (our rest frames carry no rotation, as BVH's do
not). The hips carry six channels (``Xposition Yposition Zposition Zrotation Xrotation
Yrotation``), every other joint three; rotations are Euler degrees in that order (intrinsic
z, then x, then y: ``R = Rz Rx Ry``). One line per recorded frame.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from handhold._io import atomic_write_text
from handhold.human.body import BODY_JOINTS, BODY_PARENTS

if TYPE_CHECKING:
    from handhold.sim import Simulation

__all__ = ["export_bvh"]

CM: Final = 100.0


def export_bvh(
    sim: Simulation, human: str, path: str | os.PathLike[str], *, every: int = 1
) -> Path:
    """Write ``human``'s recorded motion in ``sim`` as BVH; returns the path.

    Raises
    ------
    KeyError
        If the simulation has no such human.
    ValueError
        If no frames were recorded.
    """
    from scipy.spatial.transform import Rotation

    if human not in sim.humans:
        raise KeyError(f"the simulation has no human {human!r}")
    frames = sim.frames[::every]
    if not frames:
        raise ValueError("the simulation has no recorded frames: run it with record=True first")
    body = sim.humans[human].body
    children = {
        j: [k for k, p in enumerate(BODY_PARENTS) if p == j] for j in range(len(BODY_JOINTS))
    }
    lines = ["HIERARCHY"]

    def write(j: int, depth: int) -> None:
        pad = "  " * depth
        off = body.offsets[j] * CM if BODY_PARENTS[j] >= 0 else np.zeros(3)
        head = "ROOT" if BODY_PARENTS[j] < 0 else "JOINT"
        lines.append(f"{pad}{head} {BODY_JOINTS[j]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {off[0]:.4f} {off[1]:.4f} {off[2]:.4f}")
        if BODY_PARENTS[j] < 0:
            lines.append(
                f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
            )
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
        for c in children[j]:
            write(c, depth + 1)
        if not children[j]:
            lines.append(f"{pad}  End Site")
            lines.append(f"{pad}  {{")
            lines.append(f"{pad}    OFFSET 0.0000 {0.03 * body.stature_m * CM:.4f} 0.0000")
            lines.append(f"{pad}  }}")
        lines.append(f"{pad}}}")

    write(0, 0)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {sim.clock.step_s * every:.6f}"]
    for f in frames:
        root, hips, rot, _, _ = f.humans[human]
        pos = (root[:3, :3] @ hips + root[:3, 3]) * CM
        mats = rot.copy()
        mats[0] = root[:3, :3] @ rot[0]
        eul = Rotation.from_matrix(mats).as_euler("ZXY", degrees=True)
        vals = [*pos, *eul.ravel()]
        lines.append(" ".join(f"{v:.4f}" for v in vals))
    return atomic_write_text(path, "\n".join(lines) + "\n")
