"""Pictures and glTF files of a :class:`~handhold.shape.ShapeAnalysis`.

Faces are coloured by part (each tube its own colour, caps a darker shade of their tube's
colour; one body grey, the parts of a body split where it narrows each a pale tint of its
own, :func:`~handhold.render.body_palette`); skeletons are drawn as thick lines and
sections as thin closed loops. :func:`analysis_png` renders on the CPU (:mod:`handhold.render`);
:func:`analysis_glb` writes the same as a glTF 2.0 binary.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

from handhold.mesh import Mesh
from handhold.render import body_palette, export_glb, part_palette, render_png
from handhold.shape import ShapeAnalysis

__all__ = ["analysis_glb", "analysis_png", "face_colours"]

#: Caps are drawn in their tube's colour scaled by this, so the tip reads as part of the
#: tube yet stays visible.
CAP_SHADE = 0.7
#: Line widths in points: skeletons stand out over sections.
SKELETON_WIDTH = 3.0
SECTION_WIDTH = 1.0
SKELETON_RGB = (0.08, 0.08, 0.08)


def face_colours(analysis: ShapeAnalysis) -> npt.NDArray[np.float64]:
    """(m, 3) float64 RGB in [0, 1] for every face: tube colour, cap shade, body part
    tint (grey for a single body)."""
    n_tubes = len(analysis.tubes)
    palette = part_palette(max(n_tubes, 1))
    bodies = body_palette(max(len(analysis.bodies), 1))
    is_tube = analysis.face_labels < n_tubes
    rgb = bodies[np.clip(analysis.face_labels - n_tubes, 0, len(bodies) - 1)]
    rgb[is_tube] = palette[analysis.face_labels[is_tube]]
    caps = analysis.face_part == 2
    rgb[caps] *= CAP_SHADE
    return rgb


def _polylines(analysis: ShapeAnalysis) -> tuple[list[tuple[object, ...]], list[str]]:
    palette = part_palette(max(len(analysis.tubes), 1))
    lines: list[tuple[object, ...]] = []
    names: list[str] = []
    for t in analysis.tubes:
        if len(t.sections) > 1:
            lines.append((t.skeleton, SKELETON_RGB, False, SKELETON_WIDTH))
            names.append(f"skeleton_{t.id}")
        for s in t.sections:
            if len(s.points) >= 2:
                lines.append((s.points, palette[t.id] * 0.6, True, SECTION_WIDTH))
                names.append(f"section_{t.id}_{s.index}")
    return lines, names


def analysis_png(
    path: str | os.PathLike[str],
    mesh: Mesh,
    analysis: ShapeAnalysis,
    *,
    size: tuple[int, int] = (1024, 768),
    title: str | None = None,
) -> Path:
    """Render the analysis to a PNG (faces by part, skeletons, sections, a legend)."""
    lines, _ = _polylines(analysis)
    palette = part_palette(max(len(analysis.tubes), 1))
    legend = [
        (f"tube {t.id}: {t.kind}, r = {t.average_radius_m:.3g}", palette[t.id])
        for t in analysis.tubes[:12]
    ]
    if len(analysis.bodies) == 1:
        legend.append(("body", body_palette(1)[0]))
    elif analysis.bodies:
        tints = body_palette(len(analysis.bodies))
        shown = min(len(analysis.bodies), max(3, 16 - len(legend)))
        legend += [(f"body part {b.id}", tints[b.id]) for b in analysis.bodies[:shown]]
        if shown < len(analysis.bodies):
            legend.append((f"... {len(analysis.bodies) - shown} more body parts", tints[shown]))
    return render_png(
        path,
        mesh.vertices,
        mesh.faces,
        face_rgb=face_colours(analysis),
        polylines=lines,
        size=size,
        title=title,
        legend=legend,
    )


def analysis_glb(path: str | os.PathLike[str], mesh: Mesh, analysis: ShapeAnalysis) -> Path:
    """Write the analysis as a GLB: the mesh coloured by part, skeletons and sections as
    line primitives named ``skeleton_<tube>`` and ``section_<tube>_<index>``."""
    lines, names = _polylines(analysis)
    return export_glb(
        path,
        mesh.vertices,
        mesh.faces,
        face_rgb=face_colours(analysis),
        polylines=lines,
        node_names=names,
    )
