import { describe, expect, it } from "vitest";
import { History } from "../src/history";

describe("History", () => {
  it("undoes and redoes snapshots and knows when they differ from the file", () => {
    const h = new History({ roll: 0 });
    expect(h.dirty).toBe(false);
    h.push({ roll: 1 });
    h.push({ roll: 2 });
    expect(h.dirty).toBe(true);
    expect(h.undo()).toEqual({ roll: 1 });
    expect(h.undo()).toEqual({ roll: 0 });
    expect(h.dirty).toBe(false);
    expect(h.canUndo).toBe(false);
    expect(h.undo()).toEqual({ roll: 0 });
    expect(h.redo()).toEqual({ roll: 1 });
    h.markSaved();
    expect(h.dirty).toBe(false);
    h.push({ roll: 5 }); // drops the redo branch {roll: 2}
    expect(h.canRedo).toBe(false);
    expect(h.undo()).toEqual({ roll: 1 });
    expect(h.dirty).toBe(false);
  });

  it("ignores a push equal to the current state and copies what it keeps", () => {
    const state = { roll: 0, list: [1] };
    const h = new History(state);
    h.push({ roll: 0, list: [1] });
    expect(h.canUndo).toBe(false);
    state.list.push(2);
    expect(h.current).toEqual({ roll: 0, list: [1] });
  });

  it("keeps at most its limit", () => {
    const h = new History(0, 3);
    for (let i = 1; i <= 5; i++) h.push(i);
    expect(h.undo()).toBe(4);
    expect(h.undo()).toBe(3);
    expect(h.canUndo).toBe(false);
  });
});
