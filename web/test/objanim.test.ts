import * as THREE from "three";
import { describe, expect, it } from "vitest";
import { animationClip, buildNodes, faceOwners } from "../src/objanim";
import type { NodeJson, SmartObjectJson } from "../src/types";

const mount: NodeJson = { name: "mount", parent: null, position: [0, 1, 0], rotation: [0, 0, 0, 1], faces: [] };
const wheel: NodeJson = { name: "wheel", parent: "mount", position: [0, 0, 0], rotation: [0, 0, 0, 1], faces: [[2, 5]] };

function sample(clip: THREE.AnimationClip, target: THREE.Object3D, t: number): void {
  const mixer = new THREE.AnimationMixer(target);
  const a = mixer.clipAction(clip);
  a.play();
  mixer.setTime(t);
}

describe("smart object animations", () => {
  it("turns a node about its axis at a constant rate (the wheel's Turn)", () => {
    const clip = animationClip({ name: "Turn", node: "wheel", duration_s: 4, motion: { type: "rotate", axis: [0, 0, 1], angle_rad: Math.PI } }, wheel);
    expect(clip.name).toBe("Turn");
    expect(clip.duration).toBe(4);
    const root = new THREE.Group();
    const obj = { nodes: [mount, wheel] } as unknown as SmartObjectJson;
    const nodes = buildNodes(obj, root);
    sample(clip, root, 2);
    const q = nodes.get("wheel")!.quaternion;
    const want = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), Math.PI / 2);
    expect(q.angleTo(want)).toBeLessThan(1e-6);
    expect(nodes.get("mount")!.position.y).toBe(1);
  });

  it("slides along an axis in the node frame", () => {
    const turned: NodeJson = { ...wheel, rotation: [0, 0, Math.SQRT1_2, Math.SQRT1_2] }; // 90 deg about z
    const clip = animationClip({ name: "Open", node: "wheel", duration_s: 2, motion: { type: "translate", axis: [1, 0, 0], distance_m: 0.5 } }, turned);
    const track = clip.tracks[0];
    expect(track.name).toBe("wheel.position");
    const end = Array.from(track.values.slice(3));
    expect(end[0]).toBeCloseTo(0, 12);
    expect(end[1]).toBeCloseTo(0.5, 12); // the node's x is the object's y
  });

  it("plays keyframes as offsets from the rest transform", () => {
    const clip = animationClip(
      { name: "Lift", node: "mount", duration_s: 1, motion: { type: "keyframes", keys: [{ time_s: 0, position: [0, 0, 0], rotation: [0, 0, 0, 1] }, { time_s: 1, position: [0, 0.2, 0], rotation: [0, 0, 0, 1] }] } },
      mount,
    );
    expect(Array.from(clip.tracks[0].times)).toEqual([0, 1]);
    expect(clip.tracks[0].values[4]).toBeCloseTo(1.2, 6);
  });

  it("knows which node carries each face", () => {
    const obj = { nodes: [mount, wheel] } as unknown as SmartObjectJson;
    expect(faceOwners(obj, 6)).toEqual(["", "", "wheel", "wheel", "wheel", ""]);
  });

  it("refuses a node whose parent is not defined before it", () => {
    const obj = { nodes: [wheel] } as unknown as SmartObjectJson;
    expect(() => buildNodes(obj, new THREE.Group())).toThrow("node wheel: parent mount is not defined before it");
  });
});
