// Entry point: ask the server which page this launch is (design or view) and start it.

import "./style.css";
import { getBytes, session } from "./api";
import { setStatus } from "./dom";
import { startDesign } from "./design";
import { Stage } from "./stage";
import { startViewer } from "./viewer";

async function main(): Promise<void> {
  performance.mark("script");
  // Both downloads start before WebGL is set up (the slow part of a cold start).
  const sessionP = session();
  const meshP = sessionP.then((s) => (s.has_mesh ? getBytes("api/mesh") : null));
  meshP.catch(() => undefined);
  const canvas = document.getElementById("view") as HTMLCanvasElement;
  const panel = document.getElementById("panel")!;
  const stage = new Stage(canvas);
  performance.mark("webgl");
  const s = await sessionP;
  performance.mark("session");
  document.body.dataset.mode = s.mode;
  if (s.mode === "design") await startDesign(stage, panel, s, meshP);
  else await startViewer(stage, panel, document.getElementById("timeline")!, s, meshP);
}

main().catch((e: unknown) => {
  setStatus(e instanceof Error ? e.message : String(e), "error");
  document.body.dataset.failed = "1";
});
