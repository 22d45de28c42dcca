// Events of a run on the viewer's timeline: where they come from in a glTF file and
// how they are laid out.
//
// A run's exporter writes its events in `extras.events`, a list of
// `{ "name": "GraspClosed", "time": 1.25, ... }` (`time_s` or `t` are read too), on the
// asset, a scene or an animation. All are collected, sorted by time then name.

export interface TimelineEvent {
  name: string;
  time_s: number;
  where: string;
  detail?: string;
}

type Json = Record<string, unknown>;

function eventsOf(extras: unknown, where: string): TimelineEvent[] {
  if (typeof extras !== "object" || extras === null) return [];
  const list = (extras as Json)["events"];
  if (!Array.isArray(list)) return [];
  const out: TimelineEvent[] = [];
  for (const e of list) {
    if (typeof e !== "object" || e === null) continue;
    const ev = e as Json;
    const t = ev["time"] ?? ev["time_s"] ?? ev["t"];
    const name = ev["name"] ?? ev["event"] ?? ev["type"];
    if (typeof t !== "number" || !Number.isFinite(t) || typeof name !== "string") continue;
    const who = ev["actor"] ?? ev["human"] ?? ev["node"] ?? ev["source"];
    out.push({ name, time_s: t, where, detail: typeof who === "string" ? who : undefined });
  }
  return out;
}

/** Every event in a glTF JSON document's extras, sorted by time. */
export function eventsFromGltf(json: unknown): TimelineEvent[] {
  if (typeof json !== "object" || json === null) return [];
  const doc = json as Json;
  const out: TimelineEvent[] = [];
  out.push(...eventsOf((doc["asset"] as Json | undefined)?.["extras"], "asset"));
  out.push(...eventsOf(doc["extras"], "file"));
  const lists: [string, unknown][] = [
    ["scene", doc["scenes"]],
    ["animation", doc["animations"]],
  ];
  for (const [kind, items] of lists) {
    if (!Array.isArray(items)) continue;
    items.forEach((item: unknown, i: number) => {
      const it = item as Json | null;
      const label = typeof it?.["name"] === "string" ? (it["name"] as string) : `${kind} ${i}`;
      out.push(...eventsOf(it?.["extras"], label));
    });
  }
  return out.sort((a, b) => a.time_s - b.time_s || a.name.localeCompare(b.name));
}

/** "1:02.35" for 62.35 s. */
export function formatTime(seconds: number): string {
  const s = Math.max(0, seconds);
  const m = Math.floor(s / 60);
  const rest = s - 60 * m;
  return `${m}:${rest.toFixed(2).padStart(5, "0")}`;
}

/** A marker's position along the timeline, 0..1 (clamped). */
export function markerFraction(time_s: number, duration_s: number): number {
  if (!(duration_s > 0)) return 0;
  return Math.min(1, Math.max(0, time_s / duration_s));
}

/** The event nearest to `time_s` within `window_s`, or undefined. */
export function eventNear(
  events: TimelineEvent[],
  time_s: number,
  window_s: number,
): TimelineEvent | undefined {
  let best: TimelineEvent | undefined;
  for (const e of events) {
    const d = Math.abs(e.time_s - time_s);
    if (d <= window_s && (best === undefined || d < Math.abs(best.time_s - time_s))) best = e;
  }
  return best;
}
