// Picking a grasp region along a tube: the section nearest a point, and the range a
// drag from one section to another selects.

export type Vec3 = [number, number, number];

/** Index of the centre nearest to `p` (-1 for no centres). */
export function nearestSection(p: Vec3, centres: Vec3[]): number {
  let best = -1;
  let bestD = Infinity;
  centres.forEach((c, i) => {
    const d = (c[0] - p[0]) ** 2 + (c[1] - p[1]) ** 2 + (c[2] - p[2]) ** 2;
    if (d < bestD) {
      bestD = d;
      best = i;
    }
  });
  return best;
}

/**
 * The section range [start, stop) (stop excluded, like the file's `sections="a:b"`) of
 * a drag from section `a` to section `b` of a tube with `n` sections: both ends
 * included, widened to two sections (a region needs a segment).
 */
export function rangeFromDrag(a: number, b: number, n: number): [number, number] {
  if (n < 2) throw new Error(`a tube with ${n} section(s) has no region of two sections`);
  let lo = Math.max(0, Math.min(a, b));
  let hi = Math.min(n - 1, Math.max(a, b));
  if (hi === lo) {
    if (hi < n - 1) hi += 1;
    else lo -= 1;
  }
  return [lo, hi + 1];
}

/** A free name "Region1", "Region2", ... not in `taken`. */
export function freeName(prefix: string, taken: string[]): string {
  for (let i = 1; ; i++) {
    const name = `${prefix}${i}`;
    if (!taken.includes(name)) return name;
  }
}

/** A name the file accepts (letter or _, then letters, digits, _; at most 64). */
export function isIdentifier(name: string): boolean {
  return /^[A-Za-z_][A-Za-z0-9_]{0,63}$/.test(name);
}
