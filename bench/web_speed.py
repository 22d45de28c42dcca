"""How fast the design tool is in a real browser (Debian's chromium, driven by Playwright).

Measures, on this machine:

* **page ready**: from the start of navigation to the mesh and its tubes drawn (the page
  sets ``body[data-ready-ms]`` after the first frame with them), for the bundled mug and
  for a real mesh of over 200k faces: PSB cup 21 (``../shared/data/psb``, from the
  SHREC 2007 watertight track, a model nobody on this project made) scaled to a 12 cm
  cup and refined by splitting its long edges (the surface is unchanged, the faces are
  the mesh's own, cut smaller) to 200k-230k faces; made once into ``bench/results/``.
  Plumber runs before the server starts (``handhold design`` prints that time: it is
  the launch, not the page) and is reported apart;
* **grasp preview round trip**: from the roll field's change to the posed hand drawn
  (the page's own timing of request + response + hand placement), over many changes,
  with the server's search time beside it.

Goals (issue 13): mug ready < 2 s, 200k faces ready < 5 s, preview median < 100 ms.

Besides the wall-clock times (the goals), it prints the CPU seconds the browser processes
and the server used per page load: on a loaded machine the wall times stretch, the CPU
times much less.

Run: ``.venv/bin/python bench/web_speed.py [--loads 5] [--previews 40] [--no-big]``
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"
#: The real mesh behind the 200k-face case, its size as a cup, and the faces it is refined to.
BIG_PSB_ID = 21
BIG_SIZE_M = 0.12
BIG_FACES = (200_000, 230_000)
CHROMIUM_ARGS = [
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--no-sandbox",
    "--in-process-gpu",
]


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def _big_real() -> Path:
    """PSB cup 21 as a 12 cm cup, its long edges split until it has ~210k faces."""
    import trimesh

    sys.path.insert(0, str(REPO / "bench"))
    from _psb import scaled_cups
    from handhold.refine import split_long_edges

    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"psb{BIG_PSB_ID}-cup-{BIG_FACES[0] // 1000}k.obj"
    if path.exists():
        return path
    print(f"making {path} (once)…", flush=True)
    _, v, f = next(c for c in scaled_cups(BIG_SIZE_M) if c[0] == f"PSB cup {BIG_PSB_ID}")
    # Start from the edge of equal triangles covering the area with the middle count,
    # then scale it by the square root of the miss until the count is in range.
    area = float(trimesh.Trimesh(v, f, process=False).area)
    want = sum(BIG_FACES) / 2
    edge = (4 * area / (3**0.5 * want)) ** 0.5
    for _ in range(12):
        v2, f2, _, _ = split_long_edges(v, f, edge, max_faces=4 * BIG_FACES[1])
        if BIG_FACES[0] <= len(f2) <= BIG_FACES[1]:
            break
        edge *= (len(f2) / want) ** 0.5
    else:
        raise RuntimeError(f"could not refine PSB cup {BIG_PSB_ID} to {BIG_FACES} faces")
    mesh = trimesh.Trimesh(v2, f2, process=False)
    assert mesh.is_watertight, "the refined cup must stay closed"
    mesh.export(path)
    return path


def _tree_cpu_s() -> float:
    """CPU seconds of this process and every live process under it (the browser, its
    renderers' reaped time included via cutime/cstime), from /proc."""
    import resource

    tick = os.sysconf("SC_CLK_TCK")
    kids: dict[int, list[int]] = {}
    stats: dict[int, list[str]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        stats[int(d.name)] = fields
        kids.setdefault(int(fields[1]), []).append(int(d.name))
    total = 0.0
    todo = list(kids.get(os.getpid(), []))
    while todo:
        pid = todo.pop()
        f = stats[pid]
        total += sum(int(x) for x in f[11:15]) / tick  # utime stime cutime cstime
        todo.extend(kids.get(pid, []))
    me = resource.getrusage(resource.RUSAGE_SELF)
    return total + me.ru_utime + me.ru_stime


#: The page's performance marks, in order (web/src/main.ts, design.ts).
MARKS = (
    "script",
    "stage-start",
    "renderer",
    "webgl",
    "session",
    "mesh",
    "geometry",
    "bvh",
    "panel",
    "drawn",
)


def _loads(
    browser: Any, url: str, n: int, phases: list[dict[str, float]], cpu: list[float]
) -> list[float]:
    out = []
    for _ in range(n):
        c0 = _tree_cpu_s()
        ctx = browser.new_context(viewport={"width": 1280, "height": 800})
        page = ctx.new_page()
        page.goto(url)
        page.wait_for_selector("body[data-ready='1']", timeout=120_000)
        out.append(float(page.get_attribute("body", "data-ready-ms") or "nan") / 1000)
        phases.append(
            page.evaluate(
                "Object.fromEntries(performance.getEntriesByType('mark')"
                ".map(m => [m.name, m.startTime]))"
            )
        )
        ctx.close()
        cpu.append(_tree_cpu_s() - c0)
    return out


def _previews(browser: Any, url: str, n: int) -> tuple[list[float], list[float]]:
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    page = ctx.new_page()
    page.goto(url)
    page.wait_for_selector("body[data-ready='1']", timeout=120_000)
    page.wait_for_selector("#preview-verdict", timeout=60_000)
    page.evaluate("window.handhold.previewTimes.length = 0")
    searches = []
    for i in range(n):
        lo = -100 + (i % 10) * 2  # never the file's -110..-70: every fill is a change
        page.fill("#p-roll", f"{lo}..{lo + 40}")
        page.press("#p-roll", "Enter")
        page.wait_for_function(f"window.handhold.previewTimes.length >= {i + 1}", timeout=60_000)
        text = page.text_content("#preview-result .dim") or ""
        searches.append(float(text.split("search ")[1].split(" ms")[0]))
    times: list[float] = page.evaluate("window.handhold.previewTimes")
    ctx.close()
    return times[:n], searches


def _server_alone(session: Any, n: int) -> list[float]:
    """The preview request handled in Python with no browser drawing beside it (ms)."""
    assert session.obj is not None
    from handhold.server.convert import param_set_to_json

    region = session.obj.grasp_regions[0]
    params = param_set_to_json(region.params[0])
    req = {"tube": region.tube, "sections": list(region.sections), "params": params,
           "hand": {"preset": "p50-male"}}  # fmt: skip
    out = []
    for i in range(n):
        t0 = time.perf_counter()
        session.preview(dict(req, seed=i))
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loads", type=int, default=5, help="page loads per mesh")
    ap.add_argument("--previews", type=int, default=40, help="preview changes")
    ap.add_argument("--no-big", action="store_true", help="skip the 200k-face mesh")
    args = ap.parse_args(argv)
    from handhold.server import Session, running
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    if chromium is None:
        print("chromium not found: apt-get install chromium", file=sys.stderr)
        return 1
    work = Path(tempfile.mkdtemp(prefix="handhold-web-bench-"))
    for f in (REPO / "examples" / "mug").iterdir():
        shutil.copy(f, work / f.name)
    cases: list[tuple[str, Path, Path | None]] = [("mug (examples/mug)", work / "mug.xml", None)]
    if not args.no_big:
        big = _big_real()
        cases.append((f"PSB cup {BIG_PSB_ID}, refined", big, work / "cup-200k.xml"))
    rows = []
    marks: list[tuple[str, dict[str, float]]] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        preview: tuple[list[float], list[float]] | None = None
        alone: list[float] = []
        for label, path, out in cases:
            t0 = time.perf_counter()
            session = Session.for_design(path, output=out)
            launch_s = time.perf_counter() - t0
            faces = len(session.mesh.faces) if session.mesh is not None else 0
            phases: list[dict[str, float]] = []
            cpu: list[float] = []
            with running(session) as url:
                loads = _loads(browser, url, args.loads, phases, cpu)
                if preview is None:
                    preview = _previews(browser, url, args.previews)
                    alone = _server_alone(session, args.previews)
            rows.append((label, faces, launch_s, loads, cpu))
            marks.append(
                (label, {m: statistics.median(p.get(m, 0) for p in phases) for m in MARKS})
            )
        browser.close()
    shutil.rmtree(work, ignore_errors=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"\nmachine: {_machine()}; chromium {chromium} (software WebGL, SwiftShader)")
    print(f"load average at the end (1, 5, 15 min): {load}; on a shared machine the times grow")
    print("with it: compare runs at similar load\n")
    print(f"{'mesh':<22} {'faces':>8} {'Plumber at launch':>18} {'page ready median':>18} "
          f"{'min':>6} {'max':>6} {'CPU s/load':>10}  goal")  # fmt: skip
    for (label, faces, launch_s, loads, cpu), goal in zip(rows, ("< 2 s", "< 5 s"), strict=False):
        print(
            f"{label:<22} {faces:>8} {launch_s:>16.1f} s {statistics.median(loads):>16.2f} s "
            f"{min(loads):>6.2f} {max(loads):>6.2f} {statistics.median(cpu):>10.2f}  {goal}"
        )
    print("(CPU s/load: median CPU seconds of the browser processes and the server per load)")
    print("\nwhere the page time goes (median ms from the start of navigation):")
    print(f"{'mesh':<22} " + " ".join(f"{m:>8}" for m in MARKS))
    for label, med in marks:
        print(f"{label:<22} " + " ".join(f"{med[m]:>8.0f}" for m in MARKS))
    assert preview is not None
    times, searches = preview
    print(
        f"\ngrasp preview, mug handle, p50-male, {len(times)} roll changes: round trip median "
        f"{statistics.median(times):.0f} ms (p90 {sorted(times)[int(0.9 * len(times))]:.0f}, "
        f"max {max(times):.0f}); server search median {statistics.median(searches):.0f} ms; "
        "goal < 100 ms median"
    )
    print(
        f"the same request in Python with no browser beside it: median "
        f"{statistics.median(alone):.0f} ms (the browser's software WebGL shares the 2 cores "
        "with the search while it draws)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
