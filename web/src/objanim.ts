// A smart object's moving parts in three.js: its nodes as a hierarchy of Object3Ds at
// their rest transforms, and its animations (rotate, translate, keyframes) as
// AnimationClips on them, so the viewer plays a `Turn` exactly as the file says.

import * as THREE from "three";
import type { SmartObjectJson, NodeJson, AnimationJson } from "./types";

/** Samples per second for rotate/translate clips (the motion is a constant rate). */
export const CLIP_SAMPLES_PER_S = 30;

export function restQuaternion(n: NodeJson): THREE.Quaternion {
  const [x, y, z, w] = n.rotation;
  return new THREE.Quaternion(x, y, z, w);
}

/** Nodes as Object3Ds named like the file's nodes, parents first; returns name -> object. */
export function buildNodes(obj: SmartObjectJson, root: THREE.Object3D): Map<string, THREE.Object3D> {
  const out = new Map<string, THREE.Object3D>();
  for (const n of obj.nodes) {
    const o = new THREE.Group();
    o.name = n.name;
    o.position.set(...n.position);
    o.quaternion.copy(restQuaternion(n));
    const parent = n.parent === null ? root : out.get(n.parent);
    if (parent === undefined) throw new Error(`node ${n.name}: parent ${n.parent} is not defined before it`);
    parent.add(o);
    out.set(n.name, o);
  }
  return out;
}

/** Which node carries each face (the innermost node whose ranges hold it), or "" for the object. */
export function faceOwners(obj: SmartObjectJson, nFaces: number): string[] {
  const owner = new Array<string>(nFaces).fill("");
  for (const n of obj.nodes) {
    for (const [a, b] of n.faces) {
      for (let f = a; f < Math.min(b, nFaces); f++) owner[f] = n.name;
    }
  }
  return owner;
}

function times(duration: number): number[] {
  const k = Math.max(2, Math.ceil(duration * CLIP_SAMPLES_PER_S) + 1);
  return Array.from({ length: k }, (_, i) => (duration * i) / (k - 1));
}

/** The clip of one animation, on the node's `.position` / `.quaternion`. */
export function animationClip(anim: AnimationJson, node: NodeJson): THREE.AnimationClip {
  const rest = restQuaternion(node);
  const restPos = new THREE.Vector3(...node.position);
  const d = anim.duration_s;
  const m = anim.motion;
  const tracks: THREE.KeyframeTrack[] = [];
  if (m.type === "rotate") {
    const axis = new THREE.Vector3(...m.axis).normalize();
    const ts = times(d);
    const values: number[] = [];
    for (const t of ts) {
      const q = rest.clone().multiply(new THREE.Quaternion().setFromAxisAngle(axis, (m.angle_rad * t) / d));
      values.push(q.x, q.y, q.z, q.w);
    }
    tracks.push(new THREE.QuaternionKeyframeTrack(`${node.name}.quaternion`, ts, values));
  } else if (m.type === "translate") {
    const axis = new THREE.Vector3(...m.axis).normalize().applyQuaternion(rest);
    const ts = [0, d];
    const end = restPos.clone().addScaledVector(axis, m.distance_m);
    tracks.push(
      new THREE.VectorKeyframeTrack(`${node.name}.position`, ts, [...restPos.toArray(), ...end.toArray()]),
    );
  } else {
    const ts = m.keys.map((k) => k.time_s);
    const pos: number[] = [];
    const rot: number[] = [];
    for (const k of m.keys) {
      const p = new THREE.Vector3(...k.position).applyQuaternion(rest).add(restPos);
      const q = rest.clone().multiply(new THREE.Quaternion(...k.rotation));
      pos.push(...p.toArray());
      rot.push(q.x, q.y, q.z, q.w);
    }
    tracks.push(new THREE.VectorKeyframeTrack(`${node.name}.position`, ts, pos));
    tracks.push(new THREE.QuaternionKeyframeTrack(`${node.name}.quaternion`, ts, rot));
  }
  return new THREE.AnimationClip(anim.name, d, tracks);
}

/** Every animation of the object as clips (an animation of an unknown node is an error). */
export function objectClips(obj: SmartObjectJson): THREE.AnimationClip[] {
  return obj.animations.map((a) => {
    const node = obj.nodes.find((n) => n.name === a.node);
    if (node === undefined) throw new Error(`animation ${a.name}: node ${a.node} does not exist`);
    return animationClip(a, node);
  });
}
