import { describe, expect, it } from "vitest";
import { eventNear, eventsFromGltf, formatTime, markerFraction } from "../src/timeline";

describe("timeline events", () => {
  const doc = {
    asset: { version: "2.0", extras: { events: [{ name: "Start", time: 0 }] } },
    scenes: [{ name: "run", extras: { events: [{ name: "GraspClosed", time_s: 2.5, actor: "Anna" }] } }],
    animations: [
      { name: "walk", extras: { events: [{ name: "WalkReached", t: 1.25 }, { name: 3, time: 1 }, { name: "NoTime" }] } },
      { name: "plain" },
    ],
  };

  it("collects events from the asset, scenes and animations, sorted by time", () => {
    expect(eventsFromGltf(doc)).toEqual([
      { name: "Start", time_s: 0, where: "asset", detail: undefined },
      { name: "WalkReached", time_s: 1.25, where: "walk", detail: undefined },
      { name: "GraspClosed", time_s: 2.5, where: "run", detail: "Anna" },
    ]);
  });

  it("finds nothing in a file without extras", () => {
    expect(eventsFromGltf({ asset: { version: "2.0" } })).toEqual([]);
    expect(eventsFromGltf(null)).toEqual([]);
  });

  it("places markers and finds the nearest event", () => {
    expect(markerFraction(2.5, 10)).toBe(0.25);
    expect(markerFraction(12, 10)).toBe(1);
    expect(markerFraction(1, 0)).toBe(0);
    const events = eventsFromGltf(doc);
    expect(eventNear(events, 1.3, 0.1)?.name).toBe("WalkReached");
    expect(eventNear(events, 1.8, 0.1)).toBeUndefined();
  });

  it("formats times as m:ss.ss", () => {
    expect(formatTime(62.346)).toBe("1:02.35");
    expect(formatTime(0)).toBe("0:00.00");
    expect(formatTime(-1)).toBe("0:00.00");
  });
});
