// Entry point: ask the server which page this launch is (design or view) and start it.

import "./style.css";
import { session } from "./api";
import { setStatus } from "./dom";
import { startDesign } from "./design";
import { Stage } from "./stage";
import { startViewer } from "./viewer";

async function main(): Promise<void> {
  const canvas = document.getElementById("view") as HTMLCanvasElement;
  const panel = document.getElementById("panel")!;
  const stage = new Stage(canvas);
  const s = await session();
  document.body.dataset.mode = s.mode;
  if (s.mode === "design") await startDesign(stage, panel);
  else await startViewer(stage, panel, document.getElementById("timeline")!);
}

main().catch((e: unknown) => {
  setStatus(e instanceof Error ? e.message : String(e), "error");
  document.body.dataset.failed = "1";
});
