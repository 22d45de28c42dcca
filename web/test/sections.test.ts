import { describe, expect, it } from "vitest";
import { freeName, isIdentifier, nearestSection, rangeFromDrag } from "../src/sections";

describe("section picking", () => {
  const centres: [number, number, number][] = [
    [0, 0, 0],
    [0, 1, 0],
    [0, 2, 0],
    [0, 3, 0],
  ];

  it("finds the nearest section centre", () => {
    expect(nearestSection([0.1, 1.4, 0], centres)).toBe(1);
    expect(nearestSection([5, 9, 0], centres)).toBe(3);
    expect(nearestSection([0, 0, 0], [])).toBe(-1);
  });

  it.each([
    [1, 3, [1, 4]],
    [3, 1, [1, 4]],
    [2, 2, [2, 4]],
    [3, 3, [2, 4]],
    [0, 3, [0, 4]],
  ])("a drag from %i to %i selects %j", (a, b, want) => {
    expect(rangeFromDrag(a, b, 4)).toEqual(want);
  });

  it("refuses a tube with one section", () => {
    expect(() => rangeFromDrag(0, 0, 1)).toThrow("a tube with 1 section(s) has no region of two sections");
  });

  it("names regions the file accepts", () => {
    expect(freeName("Region", ["Region1", "Region2"])).toBe("Region3");
    expect(isIdentifier("Handle_2")).toBe(true);
    expect(isIdentifier("2Handle")).toBe(false);
    expect(isIdentifier("a b")).toBe(false);
    expect(isIdentifier("x".repeat(65))).toBe(false);
  });
});
