// Units on screen vs in the file: the page shows degrees and millimetres, the smart
// object holds radians and metres (SI). A parameter is a value or a [min, max] range,
// typed as "30" or "-30..30" (also "-30:30" or "-30 to 30").

export type ValueOrRange = number | [number, number];
export type ScreenUnit = "deg" | "mm" | "1";

const PER_SI: Record<ScreenUnit, number> = { deg: 180 / Math.PI, mm: 1000, "1": 1 };

/** SI value -> screen value (radians -> degrees, metres -> millimetres). */
export function toScreen(si: number, unit: ScreenUnit): number {
  return si * PER_SI[unit];
}

/** Screen value -> SI value. */
export function toSI(screen: number, unit: ScreenUnit): number {
  return screen / PER_SI[unit];
}

/** Shortest text that reads back to the same screen value (at most 4 decimals). */
export function formatNumber(x: number): string {
  const r = Math.round(x * 1e4) / 1e4;
  return Object.is(r, -0) ? "0" : String(r);
}

/** Three significant digits for reading, not editing: 6.2919 -> "6.29", 94.33 -> "94.3". */
export function formatReading(x: number): string {
  return x === 0 ? "0" : String(Number(x.toPrecision(3)));
}

/** The text a field shows for an SI value or range. */
export function formatValueOrRange(v: ValueOrRange, unit: ScreenUnit): string {
  if (Array.isArray(v)) {
    return `${formatNumber(toScreen(v[0], unit))}..${formatNumber(toScreen(v[1], unit))}`;
  }
  return formatNumber(toScreen(v, unit));
}

const RANGE = /^\s*([-+]?[0-9.eE+-]+)\s*(?:\.\.|:|to)\s*([-+]?[0-9.eE+-]+)\s*$/;

function parseNumber(text: string, field: string): number {
  const t = text.trim();
  const x = t === "" ? NaN : Number(t);
  if (!Number.isFinite(x)) {
    throw new Error(`${field}: ${JSON.stringify(text)} is not a number`);
  }
  return x;
}

/**
 * Parse a field's text into SI: "30" -> 0.5236 (deg), "-30..30" -> [-0.5236, 0.5236].
 * Throws an Error naming the field for text that is not a number or a range, or a
 * range with min > max, or a value outside [lo, hi] (screen units).
 */
export function parseValueOrRange(
  text: string,
  unit: ScreenUnit,
  field: string,
  lo = -Infinity,
  hi = Infinity,
): ValueOrRange {
  const m = RANGE.exec(text);
  let out: ValueOrRange;
  let bounds: [number, number];
  if (m) {
    const a = parseNumber(m[1], field);
    const b = parseNumber(m[2], field);
    if (b < a) throw new Error(`${field}: range ${a}..${b} has min > max`);
    bounds = [a, b];
    out = [toSI(a, unit), toSI(b, unit)];
  } else {
    const x = parseNumber(text, field);
    bounds = [x, x];
    out = toSI(x, unit);
  }
  if (bounds[0] < lo || bounds[1] > hi) {
    throw new Error(`${field}: ${text.trim()} must lie in [${lo}, ${hi}]`);
  }
  return out;
}

/** A positive single value (no range), in SI. */
export function parsePositive(text: string, unit: ScreenUnit, field: string): number {
  const x = parseNumber(text, field);
  if (x <= 0) throw new Error(`${field}: must be positive, got ${x}`);
  return toSI(x, unit);
}
