// Editing a smart object's moving parts, animations and slots in the page: the texts the
// fields show and read (millimetres and degrees on screen, metres and radians in the file),
// the references a rename carries along, and what a delete would leave dangling.

import * as THREE from "three";
import type { AnimationJson, MotionJson, NodeJson, Quat, SlotJson, SmartObjectJson, Vec3 } from "./types";
import { isIdentifier } from "./sections";
import { formatNumber, toSI, toScreen, type ScreenUnit } from "./units";

/** "x y z" (spaces or commas) in screen units -> SI. Throws naming the field. */
export function parseVec3(text: string, unit: ScreenUnit, field: string): Vec3 {
  const parts = text.trim().split(/[\s,]+/).filter((x) => x !== "");
  const xs = parts.map(Number);
  if (xs.length !== 3 || !xs.every(Number.isFinite)) {
    throw new Error(`${field}: expected three numbers "x y z", got ${JSON.stringify(text)}`);
  }
  return xs.map((x) => toSI(x, unit)) as Vec3;
}

export function formatVec3(v: Vec3, unit: ScreenUnit): string {
  return v.map((x) => formatNumber(toScreen(x, unit))).join(" ");
}

/** A unit quaternion as XYZ Euler angles in degrees (three.js's intrinsic X, then Y, then Z). */
export function quatToEulerDeg(q: Quat): Vec3 {
  const e = new THREE.Euler().setFromQuaternion(new THREE.Quaternion(...q).normalize(), "XYZ");
  return [e.x, e.y, e.z].map((x) => toScreen(x, "deg")) as Vec3;
}

/** XYZ Euler angles in degrees as a quaternion [x, y, z, w]; [0 0 0] is exactly [0, 0, 0, 1]. */
export function eulerDegToQuat(deg: Vec3): Quat {
  if (deg.every((d) => d === 0)) return [0, 0, 0, 1];
  const [x, y, z] = deg.map((d) => toSI(d, "deg"));
  const q = new THREE.Quaternion().setFromEuler(new THREE.Euler(x, y, z, "XYZ"));
  return [q.x, q.y, q.z, q.w];
}

export function parseRotation(text: string, field: string): Quat {
  return eulerDegToQuat(parseVec3(text, "1", field));
}

export function formatRotation(q: Quat): string {
  return quatToEulerDeg(q).map((x) => formatNumber(x)).join(" ");
}

/** Face ranges "0:120 300:410" -> [[0, 120], [300, 410]] (each START < STOP <= nFaces). */
export function parseRanges(text: string, nFaces: number, field: string): [number, number][] {
  const out: [number, number][] = [];
  for (const part of text.trim().split(/[\s,]+/).filter((x) => x !== "")) {
    const m = /^(\d+):(\d+)$/.exec(part);
    if (!m || +m[1] >= +m[2] || +m[2] > nFaces) {
      throw new Error(`${field}: ${JSON.stringify(part)} is not START:STOP with START < STOP <= ${nFaces}`);
    }
    out.push([+m[1], +m[2]]);
  }
  return out;
}

export function formatRanges(r: [number, number][]): string {
  return r.map(([a, b]) => `${a}:${b}`).join(" ");
}

/** The faces whose part is `id`, as half-open runs of consecutive indices. */
export function faceRuns(part: Int32Array, id: number): [number, number][] {
  const out: [number, number][] = [];
  let start = -1;
  for (let f = 0; f <= part.length; f++) {
    const on = f < part.length && part[f] === id;
    if (on && start < 0) start = f;
    else if (!on && start >= 0) {
      out.push([start, f]);
      start = -1;
    }
  }
  return out;
}

/** Names separated by spaces or commas, each checked as an identifier. */
export function parseNames(text: string, field: string): string[] {
  const names = text.trim().split(/[\s,]+/).filter((x) => x !== "");
  for (const n of names) if (!isIdentifier(n)) throw new Error(`${field}: ${JSON.stringify(n)} is not a name`);
  return names;
}

/**
 * Keyframes, one key a line: "TIME  X Y Z  RX RY RZ" (seconds, millimetres offset from
 * rest, XYZ Euler degrees); the rotation or the whole offset may be left out.
 */
export function parseKeys(text: string): { time_s: number; position: Vec3; rotation: Quat }[] {
  const lines = text.split("\n").map((l) => l.trim()).filter((l) => l !== "");
  if (lines.length === 0) throw new Error("keys: expected at least one line TIME X Y Z RX RY RZ");
  let last = -Infinity;
  return lines.map((line, i) => {
    const xs = line.split(/[\s,]+/).map(Number);
    if (![1, 4, 7].includes(xs.length) || !xs.every(Number.isFinite)) {
      throw new Error(`keys line ${i + 1}: expected TIME, TIME X Y Z or TIME X Y Z RX RY RZ, got ${JSON.stringify(line)}`);
    }
    if (xs[0] < 0 || xs[0] <= last) throw new Error(`keys line ${i + 1}: time ${xs[0]} must be >= 0 and after the line before`);
    last = xs[0];
    const position = (xs.length >= 4 ? xs.slice(1, 4).map((x) => toSI(x, "mm")) : [0, 0, 0]) as Vec3;
    const rotation = xs.length === 7 ? eulerDegToQuat(xs.slice(4, 7) as Vec3) : ([0, 0, 0, 1] as Quat);
    return { time_s: xs[0], position, rotation };
  });
}

export function formatKeys(keys: { time_s: number; position: Vec3; rotation: Quat }[]): string {
  return keys.map((k) => `${formatNumber(k.time_s)}  ${formatVec3(k.position, "mm")}  ${formatRotation(k.rotation)}`).join("\n");
}

/** A new motion of a type with the screen's defaults (a quarter turn about +Z, 100 mm along +X, two keys). */
export function defaultMotion(type: MotionJson["type"]): MotionJson {
  if (type === "rotate") return { type, axis: [0, 0, 1], angle_rad: toSI(90, "deg") };
  if (type === "translate") return { type, axis: [1, 0, 0], distance_m: 0.1 };
  return { type, keys: [{ time_s: 0, position: [0, 0, 0], rotation: [0, 0, 0, 1] }, { time_s: 1, position: [0, 0.1, 0], rotation: [0, 0, 0, 1] }] };
}

/** What names node `name`: its child nodes, animations, regions, positions, hand targets. */
export function nodeUsers(o: SmartObjectJson, name: string): string[] {
  return [
    ...o.nodes.filter((n) => n.parent === name).map((n) => `node ${n.name}`),
    ...o.animations.filter((a) => a.node === name).map((a) => `animation ${a.name}`),
    ...o.grasp_regions.filter((r) => r.node === name).map((r) => `grasp region ${r.name}`),
    ...o.positions.filter((p) => p.node === name).map((p) => `position ${p.name}`),
    ...o.hand_targets.filter((h) => h.node === name).map((h) => `hand target ${h.name}`),
  ];
}

/** Every name of the object's one namespace (nodes, regions, positions, ... behaviours). */
export function takenNames(o: SmartObjectJson): string[] {
  return [
    ...o.nodes.map((n) => n.name),
    ...o.grasp_regions.map((r) => r.name),
    ...o.positions.map((p) => p.name),
    ...o.hand_targets.map((h) => h.name),
    ...o.animations.map((a) => a.name),
    ...o.properties.map((p) => p.name),
    ...o.slots.map((s) => s.name),
    ...o.behaviours.map((b) => b.name),
  ];
}

/** Throws unless `name` is a free identifier of `o` (`self`: the item's current name). */
export function checkNewName(o: SmartObjectJson, name: string, self: string | null = null): void {
  if (!isIdentifier(name)) throw new Error(`${JSON.stringify(name)} is not a name (a letter or _, then letters, digits, _)`);
  if (name !== self && takenNames(o).includes(name)) throw new Error(`the name ${name} is taken in this object`);
}

/** Rename node `from` to `to`, with every reference to it. */
export function renameNode(o: SmartObjectJson, from: string, to: string): void {
  for (const n of o.nodes) {
    if (n.name === from) n.name = to;
    if (n.parent === from) n.parent = to;
  }
  for (const a of o.animations) if (a.node === from) a.node = to;
  for (const r of o.grasp_regions) if (r.node === from) r.node = to;
  for (const p of o.positions) if (p.node === from) p.node = to;
  for (const h of o.hand_targets) if (h.node === from) h.node = to;
}

/** Rename a position or hand target in the slots that use it. */
export function renameInSlots(o: SmartObjectJson, kind: "positions" | "hand_targets", from: string, to: string): void {
  for (const s of o.slots) s[kind] = s[kind].map((n) => (n === from ? to : n));
}

/** A node's rest frame in object space (its parents' transforms composed). */
export function nodeWorld(o: SmartObjectJson, name: string): THREE.Matrix4 {
  const m = new THREE.Matrix4();
  let n: NodeJson | undefined = o.nodes.find((x) => x.name === name);
  const seen = new Set<string>();
  while (n && !seen.has(n.name)) {
    seen.add(n.name);
    const local = new THREE.Matrix4().compose(new THREE.Vector3(...n.position), new THREE.Quaternion(...n.rotation), new THREE.Vector3(1, 1, 1));
    m.premultiply(local);
    const parent = n.parent;
    n = parent === null ? undefined : o.nodes.find((x) => x.name === parent);
  }
  return m;
}

/**
 * Nodes in the order the file nests them (each parent, then its children, depth first,
 * as the reader gives them back); a node whose parent is missing or among its own
 * descendants is an error naming it.
 */
export function nodesParentsFirst(nodes: NodeJson[]): NodeJson[] {
  const out: NodeJson[] = [];
  const visit = (parent: string | null) => {
    for (const n of nodes) {
      if (n.parent === parent && !out.includes(n)) {
        out.push(n);
        visit(n.name);
      }
    }
  };
  visit(null);
  const lost = nodes.find((n) => !out.includes(n));
  if (lost) {
    const exists = nodes.some((x) => x.name === lost.parent);
    throw new Error(exists ? `node ${lost.name}: its parent ${lost.parent} is one of its own children` : `node ${lost.name}: parent ${lost.parent} does not exist`);
  }
  return out;
}

export function emptySlot(name: string): SlotJson {
  return { name, positions: [], hand_targets: [], activities: [] };
}

export function newAnimation(name: string, node: string, type: MotionJson["type"]): AnimationJson {
  return { name, node, duration_s: 2, motion: defaultMotion(type) };
}
