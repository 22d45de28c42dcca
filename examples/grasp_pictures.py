"""Pictures of grasps: the README's grasp picture and a contact sheet of hands x objects.

Run from the repository root::

    .venv/bin/python examples/grasp_pictures.py                  # docs/images/grasp-mug.png
    .venv/bin/python examples/grasp_pictures.py --png g.png --glb g.glb --sheet sheet.png

It makes the bundled mug (:func:`handhold.synthetic.save_mug`), runs Plumber, grasps the
handle with a 50th-percentile female hand keeping out of the whole object (as
``handhold grasp … --png`` does), and writes the three-view picture of the skinned hand
(:func:`handhold.grasp_views.grasp_png`), and on request the skinned GLB and a contact
sheet of the four preset hands on the mug and on a free bar
(:func:`handhold.grasp_views.contact_sheet`). Deterministic: the same files every run.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import trimesh
from handhold import analyze, load_mesh, synthetic
from handhold.grasp import GraspParams, GraspRegion, ObjectSdf, grasp
from handhold.grasp_views import SheetCell, contact_sheet, grasp_glb, grasp_png
from handhold.hand import PRESETS, HandModel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--png", default="docs/images/grasp-mug.png", help="grasp picture")
    parser.add_argument("--glb", help="also write the skinned grasp GLB here")
    parser.add_argument("--sheet", help="also write a contact sheet (hands x objects) here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        mesh = load_mesh(synthetic.save_mug(Path(tmp) / "mug.obj"))
    analysis = analyze(mesh, progress=False)
    handle = analysis.tubes_of_kind("handle")[0]
    region = GraspRegion.from_analysis(analysis, handle.id)
    obstacle = ObjectSdf.from_mesh(mesh.vertices, mesh.faces)
    bar = trimesh.creation.cylinder(radius=0.015, height=0.2, sections=64)
    bar_region = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])

    hand = HandModel.preset("p50-female")
    result = grasp(region, hand, GraspParams(), obstacle=obstacle)
    state = "grasped" if result.success else f"no grasp: {result.reason}"
    png = grasp_png(
        args.png,
        result,
        mesh.vertices,
        mesh.faces,
        hand=hand,
        region_faces=handle.faces,
        title=f"bundled mug, p50-female hand: {state}",
        panel_size=(480, 420),
    )
    print(f"picture: {png}")
    if args.glb:
        glb = grasp_glb(
            args.glb, result, mesh.vertices, mesh.faces, hand=hand, region_faces=handle.faces
        )
        print(f"glb:     {glb}")
    if not args.sheet:
        return
    cells = []
    for name in PRESETS:
        h = HandModel.preset(name)
        cells.append(
            SheetCell(
                row="bundled mug",
                column=name,
                vertices=mesh.vertices,
                faces=mesh.faces,
                result=grasp(region, h, GraspParams(), obstacle=obstacle),
                hand=h,
                region_faces=handle.faces,
            )
        )
        cells.append(
            SheetCell(
                row="free bar, radius 15 mm",
                column=name,
                vertices=bar.vertices,
                faces=bar.faces,
                result=grasp(bar_region, h),
                hand=h,
            )
        )
    sheet = contact_sheet(cells, args.sheet, title="preset hands x objects")
    print(f"sheet:   {sheet}")


if __name__ == "__main__":
    main()
