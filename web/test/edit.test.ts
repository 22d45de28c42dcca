import { describe, expect, it } from "vitest";
import {
  checkNewName,
  eulerDegToQuat,
  faceRuns,
  formatKeys,
  formatRotation,
  nodesParentsFirst,
  nodeUsers,
  nodeWorld,
  parseKeys,
  parseNames,
  parseRanges,
  parseVec3,
  renameNode,
} from "../src/edit";
import type { NodeJson, SmartObjectJson } from "../src/types";

function node(name: string, parent: string | null, position: [number, number, number] = [0, 0, 0]): NodeJson {
  return { name, parent, position, rotation: [0, 0, 0, 1], faces: [] };
}

function object(): SmartObjectJson {
  return {
    name: "Wheel",
    geometry: { mesh: "w.obj", unit: "m", up: "+Y" },
    features: { n_vertices: 0, n_faces: 0, diagonal_m: 0, radii_m: [], tubes: [] },
    description: null,
    nodes: [node("mount", null, [0, 1, 0]), node("wheel", "mount", [0.5, 0, 0])],
    grasp_regions: [],
    positions: [{ name: "Front", position: [0, 0, 1], facing: [0, 0, -1], node: null }],
    hand_targets: [{ name: "Left", hand: "left", position: [0, 0, 0], rotation: [0, 0, 0, 1], node: "wheel", region: null, params: null }],
    animations: [{ name: "Turn", node: "wheel", duration_s: 2, motion: { type: "rotate", axis: [0, 0, 1], angle_rad: 1 } }],
    properties: [],
    slots: [{ name: "driver", positions: ["Front"], hand_targets: ["Left"], activities: [] }],
    behaviours: [],
  };
}

describe("fields in screen units", () => {
  it("reads x y z in millimetres as metres", () => {
    expect(parseVec3("40, 25 0", "mm", "pivot")).toEqual([0.04, 0.025, 0]);
    expect(() => parseVec3("1 2", "mm", "pivot")).toThrow('pivot: expected three numbers "x y z", got "1 2"');
  });
  it("turns degrees into a quaternion and back", () => {
    const q = eulerDegToQuat([0, 90, 0]);
    expect(q[1]).toBeCloseTo(Math.SQRT1_2, 15);
    expect(q[3]).toBeCloseTo(Math.SQRT1_2, 15);
    expect(eulerDegToQuat([0, 0, 0])).toEqual([0, 0, 0, 1]);
    expect(formatRotation(q)).toBe("0 90 0");
  });
  it("reads face ranges within the mesh", () => {
    expect(parseRanges("0:10 20:30", 30, "faces")).toEqual([[0, 10], [20, 30]]);
    expect(() => parseRanges("0:31", 30, "faces")).toThrow('faces: "0:31" is not START:STOP with START < STOP <= 30');
    expect(() => parseRanges("5:5", 30, "faces")).toThrow("is not START:STOP");
  });
  it("finds the runs of a part's faces", () => {
    expect(faceRuns(new Int32Array([1, 1, 0, 1, -1, 1]), 1)).toEqual([[0, 2], [3, 4], [5, 6]]);
    expect(faceRuns(new Int32Array([0, 0]), 1)).toEqual([]);
  });
  it("reads names and refuses what is not one", () => {
    expect(parseNames("carry, drink", "activities")).toEqual(["carry", "drink"]);
    expect(() => parseNames("carry 2x", "activities")).toThrow('activities: "2x" is not a name');
  });
});

describe("keyframes", () => {
  it("reads time, offset in mm and rotation in degrees, one key a line", () => {
    const keys = parseKeys("0\n0.5 0 20 0\n1 0 40 0 0 0 90");
    expect(keys.map((k) => k.time_s)).toEqual([0, 0.5, 1]);
    expect(keys[1].position).toEqual([0, 0.02, 0]);
    expect(keys[2].rotation[2]).toBeCloseTo(Math.SQRT1_2, 15);
    expect(formatKeys(keys)).toBe("0  0 0 0  0 0 0\n0.5  0 20 0  0 0 0\n1  0 40 0  0 0 90");
  });
  it("refuses keys out of order and lines of the wrong length", () => {
    expect(() => parseKeys("1\n0.5")).toThrow("keys line 2: time 0.5 must be >= 0 and after the line before");
    expect(() => parseKeys("1 2")).toThrow('keys line 1: expected TIME, TIME X Y Z or TIME X Y Z RX RY RZ, got "1 2"');
    expect(() => parseKeys("  \n")).toThrow("keys: expected at least one line");
  });
});

describe("nodes and names", () => {
  it("lists what uses a node", () => {
    expect(nodeUsers(object(), "wheel")).toEqual(["animation Turn", "hand target Left"]);
    expect(nodeUsers(object(), "mount")).toEqual(["node wheel"]);
  });
  it("renames a node with every reference", () => {
    const o = object();
    renameNode(o, "wheel", "rim");
    expect(o.nodes.map((n) => [n.name, n.parent])).toEqual([["mount", null], ["rim", "mount"]]);
    expect(o.animations[0].node).toBe("rim");
    expect(o.hand_targets[0].node).toBe("rim");
  });
  it("keeps one namespace", () => {
    expect(() => checkNewName(object(), "driver")).toThrow("the name driver is taken in this object");
    expect(() => checkNewName(object(), "Turn", "Turn")).not.toThrow();
    expect(() => checkNewName(object(), "9lives")).toThrow('"9lives" is not a name');
  });
  it("orders nodes parents first, depth first, and refuses a cycle", () => {
    const order = nodesParentsFirst([node("b", "a"), node("c", null), node("a", null), node("d", "b")]);
    expect(order.map((n) => n.name)).toEqual(["c", "a", "b", "d"]);
    expect(() => nodesParentsFirst([node("a", "b"), node("b", "a")])).toThrow("node a: its parent b is one of its own children");
    expect(() => nodesParentsFirst([node("a", "zz")])).toThrow("node a: parent zz does not exist");
  });
  it("composes a node's rest frame in object space", () => {
    const p = nodeWorld(object(), "wheel").elements.slice(12, 15);
    expect(p).toEqual([0.5, 1, 0]);
  });
});
