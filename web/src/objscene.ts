// A smart object as a scene graph: its nodes at rest with the faces each carries, its
// hand targets (wrist axes) and standing positions (arrows) riding on their nodes, ready
// for the clips of objanim.ts (the viewer plays them; the design page previews them).

import * as THREE from "three";
import { buildNodes, faceOwners } from "./objanim";
import { faceColouredGeometry, srgbToLinear } from "./stage";
import type { SmartObjectJson } from "./types";
import type { MeshData } from "./wire";

export function buildObjectScene(obj: SmartObjectJson, d: MeshData, root: THREE.Object3D, rgb?: Uint8Array): void {
  const owners = faceOwners(obj, d.indices.length / 3);
  const nodes = buildNodes(obj, root);
  root.updateMatrixWorld(true);
  const byOwner = new Map<string, number[]>();
  owners.forEach((o, f) => {
    const list = byOwner.get(o) ?? [];
    list.push(f);
    byOwner.set(o, list);
  });
  for (const [owner, faces] of byOwner) {
    const idx = new Uint32Array(faces.length * 3);
    const col = new Uint8Array(faces.length * 3).fill(205);
    faces.forEach((f, i) => {
      idx.set(d.indices.subarray(3 * f, 3 * f + 3), 3 * i);
      if (rgb) col.set(rgb.subarray(3 * f, 3 * f + 3), 3 * i);
    });
    const geo = faceColouredGeometry(d.positions, idx, col);
    srgbToLinear(geo);
    const parent = owner === "" ? root : nodes.get(owner)!;
    // The file's vertices are in object space at rest: bring them into the node's frame.
    geo.applyMatrix4(parent.matrixWorld.clone().invert());
    const mesh = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ vertexColors: true, roughness: 0.7 }));
    mesh.name = owner === "" ? "object" : `${owner}-mesh`;
    parent.add(mesh);
  }
  root.updateMatrixWorld(true);
  for (const h of obj.hand_targets) {
    const parent = h.node === null ? root : nodes.get(h.node)!;
    const axes = new THREE.AxesHelper(0.06);
    axes.name = `handTarget ${h.name}`;
    const frame = new THREE.Matrix4().compose(
      new THREE.Vector3(...h.position),
      new THREE.Quaternion(...h.rotation),
      new THREE.Vector3(1, 1, 1),
    );
    axes.applyMatrix4(parent.matrixWorld.clone().invert().multiply(frame));
    (axes.material as THREE.Material).depthTest = false;
    axes.renderOrder = 2;
    parent.add(axes);
  }
  for (const p of obj.positions) {
    const dir = new THREE.Vector3(...p.facing).normalize();
    const arrow = new THREE.ArrowHelper(dir, new THREE.Vector3(...p.position), 0.25, 0x2e7d32, 0.07, 0.05);
    arrow.name = `position ${p.name}`;
    (p.node === null ? root : nodes.get(p.node)!).add(arrow);
  }
}
