import { describe, expect, it } from "vitest";
import { formatValueOrRange, parsePositive, parseValueOrRange, toScreen, toSI } from "../src/units";

describe("units", () => {
  it("converts degrees and millimetres to SI and back", () => {
    expect(toSI(180, "deg")).toBeCloseTo(Math.PI, 15);
    expect(toSI(2, "mm")).toBe(0.002);
    expect(toScreen(Math.PI / 2, "deg")).toBeCloseTo(90, 12);
  });

  it.each([
    ["30", "deg", Math.PI / 6],
    ["-30..30", "deg", [-Math.PI / 6, Math.PI / 6]],
    ["-30:30", "deg", [-Math.PI / 6, Math.PI / 6]],
    [" -110 to -70 ", "deg", [(-110 * Math.PI) / 180, (-70 * Math.PI) / 180]],
    ["0.4..0.6", "1", [0.4, 0.6]],
    ["2", "mm", 0.002],
  ] as const)("parses %s (%s)", (text, unit, expected) => {
    const got = parseValueOrRange(text, unit, "roll");
    if (Array.isArray(expected)) {
      expect(Array.isArray(got)).toBe(true);
      const [a, b] = got as [number, number];
      expect(a).toBeCloseTo(expected[0], 12);
      expect(b).toBeCloseTo(expected[1], 12);
    } else expect(got as number).toBeCloseTo(expected as number, 12);
  });

  it.each([
    ["", "roll: \"\" is not a number"],
    ["abc", "roll: \"abc\" is not a number"],
    ["30..10", "roll: range 30..10 has min > max"],
    ["1.5", "roll: 1.5 must lie in [0, 1]"],
  ])("refuses %j with a message naming the field", (text, message) => {
    expect(() => parseValueOrRange(text, "1", "roll", 0, 1)).toThrow(message);
  });

  it("formats what it parses back to the same text", () => {
    expect(formatValueOrRange(parseValueOrRange("-110..-70", "deg", "roll"), "deg")).toBe("-110..-70");
    expect(formatValueOrRange(0.002, "mm")).toBe("2");
    expect(formatValueOrRange(-0.0, "deg")).toBe("0");
  });

  it("refuses a hand length that is not positive", () => {
    expect(() => parsePositive("0", "mm", "hand length")).toThrow("hand length: must be positive, got 0");
    expect(parsePositive("190", "mm", "hand length")).toBeCloseTo(0.19, 12);
  });
});
