"""A run GLB opened in Blender (headless, Debian's blender): the human imports as an
armature with its VRM bone names and its skinned body, and the animation moves the bones."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from .system_tools import system_tool

#: Blender's side: import the GLB, read the armature, its bones and two frames of a bone.
SCRIPT = r"""
import bpy, json, sys
import numpy
# Debian 12's blender 3.4 glTF importer still says np.bool, which numpy 1.24 removed.
if not hasattr(numpy, "bool"):
    numpy.bool = bool
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[-2])
arm = [o for o in bpy.data.objects if o.type == 'ARMATURE']
skinned = [o.name for o in bpy.data.objects if o.type == 'MESH'
           and any(m.type == 'ARMATURE' for m in o.modifiers)]
out = {"armatures": len(arm), "skinned": skinned, "bones": [], "knee": []}
if arm:
    a = arm[0]
    out["bones"] = [b.name for b in a.data.bones]
    scene = bpy.context.scene
    for frame in (scene.frame_start, scene.frame_end):
        scene.frame_set(frame)
        p = a.matrix_world @ a.pose.bones["leftLowerLeg"].head
        out["knee"].append([p.x, p.y, p.z])
    out["frames"] = [scene.frame_start, scene.frame_end]
json.dump(out, open(sys.argv[-1], "w"))
"""


def blender_path() -> str:
    return system_tool("blender", why="`make test` installs Debian's blender (apt-get install)")


def test_blender_imports_the_run_and_plays_the_human(tmp_path: Path) -> None:
    from handhold.export.gltf import export_run
    from handhold.human import Human
    from handhold.sim import Simulation

    blender = blender_path()
    sim = Simulation()
    ann = sim.add_human("ann", Human.preset("p50-female"))
    ann.walk_to((0.0, 0.0, 1.5))
    sim.run(1.5)
    glb = export_run(sim, tmp_path / "walk.glb", name="walk", every=3)
    script = tmp_path / "probe.py"
    script.write_text(SCRIPT)
    result = tmp_path / "out.json"
    args = ["-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script)]
    subprocess.run(
        [blender, *args, "--", str(glb), str(result)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    got = json.loads(result.read_text())
    assert got["armatures"] == 1
    assert {"hips", "spine", "leftUpperArm", "leftIndexProximal", "rightToes"} <= set(got["bones"])
    assert any(name.startswith("ann") for name in got["skinned"])
    # glTF +z forward is Blender's -y: she walked about a metre along it.
    (x0, y0, _), (x1, y1, _) = got["knee"]
    assert y0 - y1 > 0.5 and abs(x1 - x0) < 0.2
