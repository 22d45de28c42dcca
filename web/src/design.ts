// The design page: the mesh coloured by part with its tubes (skeletons, sections), a
// legend and hover info; select a tube, drag along it to choose a section range, make
// named grasp regions with named parameter sets, edit every parameter in degrees and
// millimetres, preview the grasp live for a hand size, re-run Plumber, save the XML.

import * as THREE from "three";
import { TransformControls } from "three/examples/jsm/controls/TransformControls.js";
import { acceleratedRaycast, computeBoundsTree } from "three-mesh-bvh";
import { ApiError, getBytes, getJson, postJson } from "./api";
import { el, section, setStatus } from "./dom";
import { History } from "./history";
import { objectClips } from "./objanim";
import { buildObjectScene } from "./objscene";
import {
  checkNewName,
  emptySlot,
  faceRuns,
  formatKeys,
  formatRanges,
  formatRotation,
  formatVec3,
  newAnimation,
  nodeUsers,
  nodesParentsFirst,
  nodeWorld,
  parseKeys,
  parseNames,
  parseRanges,
  parseRotation,
  parseVec3,
  renameNode,
} from "./edit";
import { freeName, isIdentifier, nearestSection, rangeFromDrag, type Vec3 } from "./sections";
import { faceColouredGeometry, srgbToLinear, Stage } from "./stage";
import type { HandJson, MotionJson, ParamSetJson, PreviewJson, Problem, RegionJson, RemapJson, SessionJson, SmartObjectJson, TubeJson } from "./types";
import { formatNumber, formatReading, formatValueOrRange, parsePositive, parseValueOrRange, type ScreenUnit } from "./units";
import { decodeMesh, f32, i8, u16, u32, type MeshData } from "./wire";

THREE.Mesh.prototype.raycast = acceleratedRaycast;
(THREE.BufferGeometry.prototype as unknown as { computeBoundsTree: typeof computeBoundsTree }).computeBoundsTree =
  computeBoundsTree;

const DIGITS = ["thumb", "index", "middle", "ring", "little"];
const SELECT_RGB = new THREE.Color(0xffc400);
/** Milliseconds between two preview requests while the designer types or drags. */
const PREVIEW_GAP_MS = 30;


interface HandChoice {
  preset: string | null;
  length_m: number;
  breadth_m: number;
}

/**
 * The hand as a three.js SkinnedMesh (linear blend skinning on the GPU, as
 * HandMesh.pose does): 16 bones whose matrices are the server's skin matrices (bind-pose
 * hand frame -> object), so a preview sends 16 matrices, not the vertices.
 */
export class SkinnedHand {
  readonly root = new THREE.Group();
  private readonly mesh: THREE.SkinnedMesh;
  private readonly bones: THREE.Bone[] = [];
  private readonly group: Int8Array;
  private readonly colours: Record<string, THREE.Color>;

  constructor(readonly data: HandJson) {
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.BufferAttribute(f32(data.vertices), 3));
    geo.setIndex(new THREE.BufferAttribute(u32(data.faces), 1));
    geo.setAttribute("skinIndex", new THREE.Uint16BufferAttribute(u16(data.joints), 4));
    geo.setAttribute("skinWeight", new THREE.BufferAttribute(f32(data.weights), 4));
    geo.setAttribute("color", new THREE.BufferAttribute(new Float32Array(data.n_vertices * 3), 3));
    geo.computeVertexNormals();
    this.group = i8(data.colour_group);
    this.colours = {
      outside: new THREE.Color(data.rgb.skin),
      touching: new THREE.Color(data.rgb.touching),
      inside: new THREE.Color(data.rgb.inside),
    };
    for (let b = 0; b < 16; b++) {
      const bone = new THREE.Bone();
      bone.matrixAutoUpdate = false;
      this.bones.push(bone);
      this.root.add(bone);
    }
    this.mesh = new THREE.SkinnedMesh(geo, new THREE.MeshStandardMaterial({ vertexColors: true, roughness: 0.6 }));
    this.mesh.name = "hand";
    this.mesh.frustumCulled = false;
    this.root.add(this.mesh);
    this.mesh.bind(new THREE.Skeleton(this.bones, this.bones.map(() => new THREE.Matrix4())), new THREE.Matrix4());
  }

  /** The posed hand's bounds (skinned on the CPU, for framing). */
  box(): THREE.Box3 {
    const b = new THREE.Box3();
    const v = new THREE.Vector3();
    const pos = this.mesh.geometry.getAttribute("position");
    this.mesh.skeleton.update();
    for (let i = 0; i < pos.count; i += 7) b.expandByPoint(this.mesh.getVertexPosition(i, v));
    return b;
  }

  /** Bend the hand: 16 column-major skin matrices, and each capsule's state. */
  pose(skin: number[], states: string[]): void {
    this.bones.forEach((b, i) => {
      b.matrix.fromArray(skin, 16 * i);
      b.matrixWorldNeedsUpdate = true;
    });
    const col = this.mesh.geometry.getAttribute("color") as THREE.BufferAttribute;
    const skinRgb = this.colours.outside;
    for (let v = 0; v < this.group.length; v++) {
      const g = this.group[v];
      const c = g < 0 ? skinRgb : this.colours[states[g]] ?? skinRgb;
      col.setXYZ(v, c.r, c.g, c.b);
    }
    col.needsUpdate = true;
    this.root.visible = true;
  }
}

export class DesignPage {
  private obj: SmartObjectJson;
  private history: History<SmartObjectJson>;
  private mesh!: THREE.Mesh;
  private meshData!: MeshData;
  private overlay = new THREE.Group();
  private rangeMarks = new THREE.Group();
  private handMesh: SkinnedHand | null = null;
  private hands = new Map<string, SkinnedHand>();
  private selectedTube: number | null = null;
  private pendingRange: [number, number] | null = null;
  private region: string | null = null;
  private setIndex = 0;
  private hand: HandChoice;
  private seedOffset = 0;
  private previewBusy = false;
  private previewAgain = false;
  private lastPreview: PreviewJson | null = null;
  private drag: { tube: number; from: number; to: number } | null = null;
  readonly previewTimes: number[] = [];
  private gizmo: TransformControls;
  private markers = new THREE.Group();
  /** What the gizmo moves: a hand target, a position, or a node's rest frame (its pivot). */
  private placed: ["handTarget" | "position" | "node", string] | null = null;
  /** The node, animation and slot open for editing. */
  private selNode: string | null = null;
  private selAnim: string | null = null;
  private selSlot: string | null = null;
  /** Regions a Plumber re-run could not carry over to the new tubes (see remap.py). */
  private unmatched: RemapJson[] = [];
  private remapNotes: string[] = [];

  constructor(
    private readonly stage: Stage,
    private s: SessionJson,
    private readonly panel: HTMLElement,
    private meshBytes: Promise<ArrayBuffer | null>,
  ) {
    this.obj = s.object!;
    this.history = new History(this.obj);
    const presets = Object.keys(s.hand_presets);
    const first = presets.includes("p50-male") ? "p50-male" : presets[0];
    const [l, b] = s.hand_presets[first];
    this.hand = { preset: first, length_m: l, breadth_m: b };
    this.region = this.obj.grasp_regions[0]?.name ?? null;
    stage.scene.add(this.overlay, this.rangeMarks, this.markers);
    this.gizmo = new TransformControls(stage.camera, stage.canvas);
    this.gizmo.setSize(0.8);
    this.gizmo.addEventListener("dragging-changed", (e) => {
      stage.controls.enabled = !(e as unknown as { value: boolean }).value;
    });
    this.gizmo.addEventListener("change", () => stage.requestRender());
    this.gizmo.addEventListener("mouseUp", () => this.gizmoMoved());
    stage.scene.add(this.gizmo.getHelper());
    stage.onFrame((dt) => this.anim?.mixer.update(dt));
  }

  // ---- hand targets and positions: markers and the transform gizmo -------------------

  private drawMarkers(): void {
    this.gizmo.detach();
    this.markers.clear();
    const size = (this.mesh?.geometry.boundingSphere?.radius ?? 0.1) * 0.5;
    for (const h of this.obj.hand_targets) {
      const g = new THREE.Group();
      g.name = `handTarget:${h.name}`;
      g.position.set(...h.position);
      g.quaternion.set(...h.rotation);
      const axes = new THREE.AxesHelper(size);
      (axes.material as THREE.Material).depthTest = false;
      axes.renderOrder = 4;
      g.add(axes);
      this.markers.add(g);
    }
    for (const p of this.obj.positions) {
      const g = new THREE.Group();
      g.name = `position:${p.name}`;
      g.position.set(...p.position);
      const f = new THREE.Vector3(...p.facing);
      g.rotation.y = Math.atan2(f.x, f.z);
      g.add(new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), size * 2, 0x2e7d32, size * 0.5, size * 0.35));
      this.markers.add(g);
    }
    for (const n of this.obj.nodes) {
      const g = new THREE.Group();
      g.name = `node:${n.name}`;
      nodeWorld(this.obj, n.name).decompose(g.position, g.quaternion, g.scale);
      const axes = new THREE.AxesHelper(size * 0.7);
      (axes.material as THREE.Material).depthTest = false;
      axes.renderOrder = 4;
      g.add(axes, new THREE.Mesh(new THREE.SphereGeometry(size * 0.06, 10, 6), new THREE.MeshBasicMaterial({ color: 0x6a1b9a, depthTest: false })));
      this.markers.add(g);
    }
    if (this.placed) {
      const o = this.markers.getObjectByName(`${this.placed[0]}:${this.placed[1]}`);
      if (o && this.anim) {
        // no gizmo while an animation plays (the markers are hidden)
      } else if (o) {
        this.gizmo.attach(o);
        this.gizmo.showX = this.gizmo.showZ = this.placed[0] !== "position" || this.gizmo.mode === "translate";
      } else this.placed = null; // undone or deleted
    }
    this.stage.requestRender();
  }

  private gizmoMoved(): void {
    const o = this.gizmo.object;
    if (!o || !this.placed) return;
    const [kind, name] = this.placed;
    const pos = o.position.toArray() as Vec3;
    this.edit((obj) => {
      if (kind === "node") {
        const n = obj.nodes.find((x) => x.name === name)!;
        // The node's new rest frame relative to its parent (the gizmo moves it in object space).
        const parent = n.parent === null ? new THREE.Matrix4() : nodeWorld(obj, n.parent);
        const local = parent.invert().multiply(new THREE.Matrix4().compose(o.position, o.quaternion.clone().normalize(), new THREE.Vector3(1, 1, 1)));
        const p = new THREE.Vector3();
        const q = new THREE.Quaternion();
        local.decompose(p, q, new THREE.Vector3());
        n.position = p.toArray() as Vec3;
        n.rotation = [q.x, q.y, q.z, q.w];
      } else if (kind === "handTarget") {
        const h = obj.hand_targets.find((x) => x.name === name)!;
        h.position = pos;
        const q = o.quaternion.clone().normalize();
        h.rotation = [q.x, q.y, q.z, q.w];
      } else {
        const p = obj.positions.find((x) => x.name === name)!;
        p.position = pos;
        const f = new THREE.Vector3(0, 0, 1).applyQuaternion(o.quaternion);
        p.facing = [f.x, 0, f.z];
      }
    });
  }

  /** A select of the object's nodes ("(the object)": none) that edits one `node` field. */
  private nodeChoice(label: string, id: string, value: string | null, apply: (o: SmartObjectJson, v: string | null) => void): HTMLElement {
    const sel = el("select", { id }, el("option", { value: "", text: "(the object)", selected: value === null }),
      ...this.obj.nodes.map((n) => el("option", { value: n.name, text: n.name, selected: n.name === value })));
    sel.onchange = () => this.edit((o) => apply(o, sel.value || null));
    return el("label", { class: "field" }, el("span", { text: label }), sel);
  }

  /** A hand target where the previewed grasp puts the wrist (for the region's set). */
  addHandTargetFromPreview(name: string): void {
    const r = this.lastPreview as (PreviewJson & { wrist_in_object?: number[] }) | null;
    const reg = this.currentRegion();
    const set = this.currentSet();
    if (!r?.success || !r.wrist_in_object || !reg || !set) throw new Error("preview a grasp first");
    if (!isIdentifier(name)) throw new Error(`${JSON.stringify(name)} is not a name`);
    const m = new THREE.Matrix4().fromArray(r.wrist_in_object).transpose();
    const p = new THREE.Vector3();
    const q = new THREE.Quaternion();
    m.decompose(p, q, new THREE.Vector3());
    this.placed = ["handTarget", name];
    this.edit((o) => {
      o.hand_targets.push({ name, hand: (r.hand.side as "left" | "right"), position: p.toArray() as Vec3, rotation: [q.x, q.y, q.z, q.w], node: reg.node, region: reg.name, params: set.name });
    });
  }

  private targetsBox(): HTMLElement {
    const chips = [
      ...this.obj.hand_targets.map((h) => ["handTarget", h.name] as const),
      ...this.obj.positions.map((p) => ["position", p.name] as const),
    ].map(([kind, name]) => {
      const on = this.placed?.[0] === kind && this.placed[1] === name;
      const b = el("button", { class: `chip${on ? " on" : ""}`, "data-placed": `${kind}:${name}`, text: `${kind === "handTarget" ? "✋" : "⬆"} ${name}` });
      b.onclick = () => {
        this.placed = on ? null : [kind, name];
        this.drawMarkers();
        this.render();
      };
      return b;
    });
    const move = el("button", { id: "gizmo-move", text: "move", class: `chip${this.gizmo.mode === "translate" ? " on" : ""}` });
    move.onclick = () => {
      this.gizmo.setMode("translate");
      this.drawMarkers();
      this.render();
    };
    const turn = el("button", { id: "gizmo-rotate", text: "rotate", class: `chip${this.gizmo.mode === "rotate" ? " on" : ""}` });
    turn.onclick = () => {
      this.gizmo.setMode("rotate");
      this.drawMarkers();
      this.render();
    };
    const name = el("input", { id: "target-name", value: freeName("HandTarget", this.obj.hand_targets.map((h) => h.name)), size: 12 });
    const add = el("button", { id: "add-target", text: "Hand target from preview" });
    const msg = el("div", { class: "error" });
    add.onclick = () => {
      try {
        this.addHandTargetFromPreview(name.value.trim());
      } catch (e) {
        msg.textContent = (e as Error).message;
      }
    };
    const del = el("button", { id: "delete-placed", text: "Delete", disabled: this.placed === null });
    del.onclick = () => {
      const [kind, n] = this.placed!;
      this.placed = null;
      this.edit((o) => {
        if (kind === "handTarget") o.hand_targets = o.hand_targets.filter((h) => h.name !== n);
        else o.positions = o.positions.filter((p) => p.name !== n);
      });
    };
    const placed = this.placed;
    let rides: HTMLElement | null = null;
    if (placed && placed[0] !== "node") {
      const [kind, n] = placed;
      const item = kind === "handTarget" ? this.obj.hand_targets.find((h) => h.name === n) : this.obj.positions.find((p) => p.name === n);
      rides = this.nodeChoice("moves with", "placed-node", item?.node ?? null, (o, v) => {
        const it = kind === "handTarget" ? o.hand_targets.find((h) => h.name === n) : o.positions.find((p) => p.name === n);
        if (it) it.node = v;
      });
    }
    return section(
      "Hand targets and positions",
      el("div", { class: "chips" }, ...chips),
      el("div", { class: "row" }, el("span", { class: "dim", text: "gizmo:" }), move, turn, del),
      rides,
      el("div", { class: "row" }, name, add),
      msg,
    );
  }

  // ---- animations: previewed on their nodes, hand targets following ----------------------

  private anim: { root: THREE.Group; mixer: THREE.AnimationMixer; name: string } | null = null;

  /** Play animation `name` of the edited object (unsaved edits included); null stops. */
  previewAnimation(name: string | null): void {
    if (this.anim) {
      this.stage.scene.remove(this.anim.root);
      this.anim = null;
    }
    const shown = name === null;
    if (!shown) this.gizmo.detach();
    this.mesh.visible = this.overlay.visible = this.rangeMarks.visible = this.markers.visible = shown;
    if (this.handMesh) this.handMesh.root.visible = shown && this.lastPreview?.success === true;
    this.stage.animating = !shown;
    if (name !== null) {
      const root = new THREE.Group();
      buildObjectScene(this.obj, this.meshData, root, this.meshData.rgb);
      const clip = objectClips(this.obj).find((c) => c.name === name)!;
      const mixer = new THREE.AnimationMixer(root);
      mixer.clipAction(clip).play();
      this.stage.scene.add(root);
      this.anim = { root, mixer, name };
      this.selAnim = name;
    }
    this.render();
    if (shown) this.drawMarkers();
    this.stage.requestRender();
  }

  /** A "name [extra] [New …]" row: `make(name)` adds the item (a free name is checked first). */
  private newRow(inputId: string, prefix: string, taken: string[], buttonId: string, label: string, make: (name: string) => void, ...extra: HTMLElement[]): HTMLElement[] {
    const name = el("input", { id: inputId, value: freeName(prefix, taken), size: 10 });
    const add = el("button", { id: buttonId, text: label });
    const msg = el("div", { class: "error" });
    add.onclick = () => {
      try {
        const n = name.value.trim();
        checkNewName(this.obj, n);
        make(n);
      } catch (e) {
        msg.textContent = (e as Error).message;
      }
    };
    return [el("div", { class: "row" }, name, ...extra, add), msg];
  }

  /** A text field that applies its value to the object on change, or shows why not. */
  private textField(label: string, attrs: Record<string, string>, value: string, apply: (text: string, o: SmartObjectJson) => void, hint = ""): HTMLElement {
    const input = el("input", { ...attrs, value, size: 16 });
    const err = el("span", { class: "error" });
    input.onchange = () => {
      try {
        apply(input.value, structuredClone(this.obj)); // a dry run: throws before any edit
        this.edit((o) => apply(input.value, o));
      } catch (e) {
        err.textContent = (e as Error).message;
        input.classList.add("bad");
      }
    };
    return el("label", { class: "field" }, el("span", { text: label }), input, hint ? el("span", { class: "dim", text: hint }) : null, err);
  }

  private animationsBox(): HTMLElement {
    const rows = this.obj.animations.map((a) => {
      const on = this.anim?.name === a.name;
      const b = el("button", { class: `chip${on ? " on" : ""}`, "data-animation": a.name, text: `${on ? "■" : "▶"} ${a.name} (${a.motion.type} ${a.node}, ${formatReading(a.duration_s)} s)` });
      b.onclick = () => {
        this.selAnim = a.name;
        this.previewAnimation(on ? null : a.name);
      };
      const edit = el("button", { class: `chip${this.selAnim === a.name ? " on" : ""}`, "data-edit-animation": a.name, text: "edit" });
      edit.onclick = () => {
        this.selAnim = this.selAnim === a.name ? null : a.name;
        this.render();
      };
      return el("div", { class: "row" }, b, edit);
    });
    const body: (HTMLElement | null)[] = rows.length ? rows : [el("p", { class: "dim", text: "this object has no animations" })];
    const a = this.obj.animations.find((x) => x.name === this.selAnim);
    if (a) {
      const i = this.obj.animations.indexOf(a);
      const at = (o: SmartObjectJson) => o.animations[i];
      const nodeSel = el("select", { id: "anim-node" }, ...this.obj.nodes.map((n) => el("option", { value: n.name, text: n.name, selected: n.name === a.node })));
      nodeSel.onchange = () => this.edit((o) => (at(o).node = nodeSel.value));
      const typeSel = el("select", { id: "anim-type" }, ...(["rotate", "translate", "keyframes"] as const).map((t) => el("option", { value: t, text: t, selected: t === a.motion.type })));
      typeSel.onchange = () => this.edit((o) => (at(o).motion = newAnimation("x", "x", typeSel.value as MotionJson["type"]).motion));
      const m = a.motion;
      const motion: HTMLElement[] = [];
      if (m.type === "rotate" || m.type === "translate") {
        motion.push(
          this.textField("axis (node)", { id: "anim-axis" }, formatVec3(m.axis, "1"), (t, o) => {
            const v = parseVec3(t, "1", "axis");
            if (v.every((x) => x === 0)) throw new Error("axis: must not be zero");
            (at(o).motion as { axis: Vec3 }).axis = v;
          }),
        );
      }
      if (m.type === "rotate") {
        motion.push(this.textField("angle", { id: "anim-angle" }, formatNumber((m.angle_rad * 180) / Math.PI), (t, o) => {
          const v = parseValueOrRange(t, "deg", "angle");
          if (Array.isArray(v)) throw new Error("angle: one value, not a range");
          (at(o).motion as { angle_rad: number }).angle_rad = v;
        }, "°"));
      } else if (m.type === "translate") {
        motion.push(this.textField("distance", { id: "anim-distance" }, formatNumber(m.distance_m * 1000), (t, o) => {
          const v = parseValueOrRange(t, "mm", "distance");
          if (Array.isArray(v)) throw new Error("distance: one value, not a range");
          (at(o).motion as { distance_m: number }).distance_m = v;
        }, "mm"));
      } else {
        const area = el("textarea", { id: "anim-keys", rows: 4, cols: 40 });
        area.value = formatKeys(m.keys);
        const err = el("div", { class: "error", id: "anim-keys-error" });
        area.onchange = () => {
          try {
            const keys = parseKeys(area.value);
            const last = keys[keys.length - 1].time_s;
            if (last > a.duration_s) throw new Error(`keys: the last key (${last} s) is after the end (${a.duration_s} s)`);
            this.edit((o) => (at(o).motion = { type: "keyframes", keys }));
          } catch (e) {
            err.textContent = (e as Error).message;
          }
        };
        motion.push(el("div", { class: "dim", text: "keys: TIME s  X Y Z mm  RX RY RZ ° (offsets from rest), one a line" }), area, err);
      }
      const del = el("button", { id: "delete-animation", text: "Delete animation" });
      del.onclick = () => {
        this.selAnim = null;
        if (this.anim?.name === a.name) this.previewAnimation(null);
        this.edit((o) => o.animations.splice(i, 1));
      };
      body.push(
        el("div", { class: "sub" },
          this.textField("name", { id: "anim-name" }, a.name, (t, o) => {
            checkNewName(o, t.trim(), a.name);
            at(o).name = t.trim();
            this.selAnim = t.trim();
          }),
          el("label", { class: "field" }, el("span", { text: "node" }), nodeSel),
          this.textField("duration", { id: "anim-duration" }, formatNumber(a.duration_s), (t, o) => {
            at(o).duration_s = parsePositive(t, "1", "duration");
          }, "s"),
          el("label", { class: "field" }, el("span", { text: "motion" }), typeSel),
          ...motion,
          del,
        ),
      );
    }
    const type = el("select", { id: "animation-type" }, ...["rotate", "translate", "keyframes"].map((t) => el("option", { value: t, text: t })));
    body.push(
      ...this.newRow("animation-name", "Anim", this.obj.animations.map((x) => x.name), "add-animation", "New animation", (n) => {
        const node = this.selNode ?? this.obj.nodes[0]?.name;
        if (node === undefined) throw new Error("make a node first (Moving parts): an animation moves a node");
        this.selAnim = n;
        this.edit((o) => o.animations.push(newAnimation(n, node, type.value as MotionJson["type"])));
      }, type),
    );
    return section("Animations", ...body);
  }

  // ---- nodes: the moving parts ------------------------------------------------------------

  private nodesBox(): HTMLElement {
    const chips = this.obj.nodes.map((n) => {
      const b = el("button", { class: `chip${n.name === this.selNode ? " on" : ""}`, "data-node": n.name, text: `${n.parent ? `${n.parent} › ` : ""}${n.name}` });
      b.onclick = () => {
        const on = this.selNode === n.name;
        this.selNode = on ? null : n.name;
        this.placed = on ? null : ["node", n.name];
        this.drawMarkers();
        this.render();
      };
      return b;
    });
    const body: (HTMLElement | null)[] = [el("div", { class: "chips" }, ...chips)];
    const n = this.obj.nodes.find((x) => x.name === this.selNode);
    const nFaces = this.meshData ? this.meshData.indices.length / 3 : 0;
    if (n) {
      const at = (o: SmartObjectJson) => o.nodes.find((x) => x.name === n.name)!;
      const parent = el("select", { id: "node-parent" }, el("option", { value: "", text: "(the object)", selected: n.parent === null }),
        ...this.obj.nodes.filter((x) => x.name !== n.name).map((x) => el("option", { value: x.name, text: x.name, selected: x.name === n.parent })));
      const perr = el("span", { class: "error" });
      parent.onchange = () => {
        const next = structuredClone(this.obj);
        at(next).parent = parent.value || null;
        try {
          next.nodes = nodesParentsFirst(next.nodes);
        } catch (e) {
          perr.textContent = (e as Error).message;
          return;
        }
        this.edit((o) => {
          at(o).parent = parent.value || null;
          o.nodes = nodesParentsFirst(o.nodes);
        });
      };
      const take = el("button", { id: "node-take-tube", text: "+ faces of the selected tube", disabled: this.selectedTube === null });
      take.onclick = () => {
        const runs = faceRuns(this.meshData.part, this.selectedTube!);
        this.edit((o) => (at(o).faces = [...at(o).faces, ...runs]));
      };
      const users = nodeUsers(this.obj, n.name);
      const del = el("button", { id: "delete-node", text: "Delete node" });
      const derr = el("span", { class: "error", id: "delete-node-error" });
      del.onclick = () => {
        if (users.length) {
          derr.textContent = `node ${n.name} is used by ${users.join(", ")}: change or delete those first`;
          return;
        }
        this.selNode = null;
        this.placed = null;
        this.edit((o) => (o.nodes = o.nodes.filter((x) => x.name !== n.name)));
      };
      body.push(
        el("div", { class: "sub" },
          this.textField("name", { id: "node-name" }, n.name, (t, o) => {
            checkNewName(o, t.trim(), n.name);
            renameNode(o, n.name, t.trim());
            this.selNode = t.trim();
            if (this.placed?.[0] === "node") this.placed = ["node", t.trim()];
          }),
          el("label", { class: "field" }, el("span", { text: "parent" }), parent, perr),
          this.textField("pivot", { id: "node-position" }, formatVec3(n.position, "mm"), (t, o) => {
            at(o).position = parseVec3(t, "mm", "pivot");
          }, "mm"),
          this.textField("rotation", { id: "node-rotation" }, formatRotation(n.rotation), (t, o) => {
            at(o).rotation = parseRotation(t, "rotation");
          }, "° XYZ"),
          this.textField("faces", { id: "node-faces" }, formatRanges(n.faces), (t, o) => {
            at(o).faces = parseRanges(t, nFaces, "faces");
          }),
          el("div", { class: "row" }, take, del),
          derr,
          el("div", { class: "dim", text: "Faces: START:STOP ranges. The gizmo moves the pivot (the node's rest frame); the faces stay where the mesh has them." }),
        ),
      );
    }
    const label = this.selectedTube === null ? "New node" : `New node from tube ${this.selectedTube}`;
    body.push(
      ...this.newRow("node-new-name", "part", this.obj.nodes.map((x) => x.name), "add-node", label, (nm) => {
        const t = this.tube(this.selectedTube);
        // A node made from a selected tube carries its faces, its pivot at the tube's end 0.
        const faces = t ? faceRuns(this.meshData.part, t.id) : [];
        const position: Vec3 = t ? [...t.sections[0].centre] : [0, 0, 0];
        this.selNode = nm;
        this.placed = ["node", nm];
        this.edit((o) => o.nodes.push({ name: nm, parent: null, position, rotation: [0, 0, 0, 1], faces }));
      }),
    );
    return section("Moving parts (nodes)", ...body);
  }

  // ---- slots ------------------------------------------------------------------------------

  private slotsBox(): HTMLElement {
    const chips = this.obj.slots.map((sl) => {
      const b = el("button", { class: `chip${sl.name === this.selSlot ? " on" : ""}`, "data-slot": sl.name, text: sl.name });
      b.onclick = () => {
        this.selSlot = this.selSlot === sl.name ? null : sl.name;
        this.render();
      };
      return b;
    });
    const body: (HTMLElement | null)[] = [el("div", { class: "chips" }, ...chips)];
    const sl = this.obj.slots.find((x) => x.name === this.selSlot);
    if (sl) {
      const i = this.obj.slots.indexOf(sl);
      const boxes = (kind: "positions" | "hand_targets", names: string[], attr: string): HTMLElement[] =>
        names.length === 0 ? [el("span", { class: "dim", text: `(the object has no ${kind === "positions" ? "positions" : "hand targets"})` })] : names.map((nm) => {
          const box = el("input", { type: "checkbox", [attr]: nm, checked: sl[kind].includes(nm) });
          box.onchange = () =>
            this.edit((o) => {
              const now = o.slots[i][kind].filter((x) => x !== nm);
              if (box.checked) now.push(nm);
              o.slots[i][kind] = names.filter((x) => now.includes(x));
            });
          return el("label", { class: "check" }, box, nm);
        });
      const del = el("button", { id: "delete-slot", text: "Delete slot" });
      del.onclick = () => {
        this.selSlot = null;
        this.edit((o) => o.slots.splice(i, 1));
      };
      body.push(
        el("div", { class: "sub" },
          this.textField("name", { id: "slot-name" }, sl.name, (t, o) => {
            checkNewName(o, t.trim(), sl.name);
            o.slots[i].name = t.trim();
            this.selSlot = t.trim();
          }),
          el("div", { class: "field" }, el("span", { text: "entered from" }), ...boxes("positions", this.obj.positions.map((p) => p.name), "data-slot-position")),
          el("div", { class: "field" }, el("span", { text: "hand targets" }), ...boxes("hand_targets", this.obj.hand_targets.map((h) => h.name), "data-slot-target")),
          this.textField("activities", { id: "slot-activities" }, sl.activities.join(" "), (t, o) => {
            o.slots[i].activities = parseNames(t, "activities");
          }, "names, spaces between"),
          del,
        ),
      );
    }
    body.push(
      ...this.newRow("slot-new-name", "slot", this.obj.slots.map((x) => x.name), "add-slot", "New slot", (nm) => {
        this.selSlot = nm;
        this.edit((o) => o.slots.push(emptySlot(nm)));
      }),
    );
    return section("Slots", ...body);
  }

  // ---- properties and behaviours ----------------------------------------------------------

  private propertiesBox(): HTMLElement {
    const rows = this.obj.properties.map((p, i) => {
      const shown = Array.isArray(p.value) ? (p.value as number[]).join(" ") : String(p.value);
      const input = el("input", { "data-property": p.name, value: shown, size: 14 });
      const err = el("span", { class: "error" });
      input.onchange = () => {
        const t = input.value.trim();
        let value: unknown = t;
        if (p.type === "float" || p.type === "integer") value = Number(t);
        else if (p.type === "boolean") value = t === "true";
        else if (p.type === "vec3") value = t.split(/\s+/).map(Number);
        if ((p.type === "float" || p.type === "integer") && !Number.isFinite(value as number)) {
          err.textContent = `${p.name}: expected a number`;
          return;
        }
        this.edit((o) => {
          o.properties[i].value = value;
        });
      };
      return el("label", { class: "field" }, el("span", { text: `${p.name}${p.unit ? ` (${p.unit})` : ""}` }), input, err);
    });
    const pname = el("input", { id: "property-name", placeholder: "name", size: 8 });
    const pvalue = el("input", { id: "property-value", placeholder: "value", size: 8 });
    const add = el("button", { id: "add-property", text: "Add property" });
    const msg = el("div", { class: "error" });
    add.onclick = () => {
      const n = pname.value.trim();
      if (!isIdentifier(n)) {
        msg.textContent = `${JSON.stringify(n)} is not a name`;
        return;
      }
      const num = Number(pvalue.value);
      const value = pvalue.value.trim() !== "" && Number.isFinite(num) ? num : pvalue.value;
      this.edit((o) => {
        o.properties.push({ name: n, value, type: typeof value === "number" ? "float" : "string", unit: null });
      });
    };
    const scripts = this.obj.behaviours.map((b, i) => {
      const area = el("textarea", { "data-behaviour": b.name, rows: 5, cols: 40 });
      area.value = b.script;
      area.onchange = () =>
        this.edit((o) => {
          o.behaviours[i].script = area.value;
        });
      return el("div", {}, el("div", { class: "dim", text: `behaviour ${b.name}${b.activity ? ` (${b.activity})` : ""}` }), area);
    });
    return section("Properties and behaviours", ...rows, el("div", { class: "row" }, pname, pvalue, add), msg, ...scripts);
  }

  async start(): Promise<void> {
    await this.loadMesh();
    this.drawTubes();
    this.drawMarkers();
    this.bindPointer();
    this.bindKeys();
    window.addEventListener("beforeunload", (ev) => {
      if (this.history.dirty) {
        ev.preventDefault();
        ev.returnValue = "";
      }
    });
    this.render();
    const tube = this.currentRegion()?.tube;
    if (tube !== undefined) this.selectTube(tube);
    performance.mark("panel");
    await drawn();
    performance.mark("drawn");
    // Milliseconds from the start of navigation to the mesh and tubes on screen.
    document.body.dataset.readyMs = performance.now().toFixed(0);
    document.body.dataset.ready = "1";
    if (this.currentRegion()) this.requestPreview();
  }

  // ---- mesh and tubes -------------------------------------------------------------

  private async loadMesh(): Promise<void> {
    const bytes = await this.meshBytes;
    this.meshBytes = Promise.resolve(null); // a re-run fetches the new colours
    this.meshData = decodeMesh(bytes ?? (await getBytes("api/mesh")));
    performance.mark("mesh");
    const d = this.meshData;
    const geo = faceColouredGeometry(d.positions, d.indices, d.rgb);
    srgbToLinear(geo);
    performance.mark("geometry");
    (geo as unknown as { computeBoundsTree: () => void }).computeBoundsTree();
    performance.mark("bvh");
    const mat = new THREE.MeshStandardMaterial({ vertexColors: true, roughness: 0.75, metalness: 0.0, side: THREE.DoubleSide });
    if (this.mesh) {
      this.mesh.geometry.dispose();
      this.mesh.geometry = geo;
    } else {
      this.mesh = new THREE.Mesh(geo, mat);
      this.mesh.name = "object";
      this.stage.scene.add(this.mesh);
      this.stage.frame(geo.boundingBox!);
    }
    this.stage.requestRender();
  }

  private drawTubes(): void {
    this.overlay.clear();
    for (const t of this.s.tubes) {
      const skeleton = t.sections.map((x) => new THREE.Vector3(...x.centre));
      if (skeleton.length > 1) {
        const line = new THREE.Line(
          new THREE.BufferGeometry().setFromPoints(skeleton),
          new THREE.LineBasicMaterial({ color: 0x141414, depthTest: false, transparent: true, opacity: 0.85 }),
        );
        line.renderOrder = 2;
        this.overlay.add(line);
      }
      const ring = new THREE.Color(t.colour).multiplyScalar(0.6);
      for (const sec of t.sections) {
        if (sec.points.length < 6) continue;
        const g = new THREE.BufferGeometry();
        g.setAttribute("position", new THREE.Float32BufferAttribute(sec.points, 3));
        const loop = new THREE.LineLoop(g, new THREE.LineBasicMaterial({ color: ring }));
        loop.userData = { tube: t.id, section: sec.index };
        this.overlay.add(loop);
      }
    }
    this.stage.requestRender();
  }

  private drawRange(): void {
    this.rangeMarks.clear();
    const t = this.tube(this.selectedTube);
    if (!t) return;
    const range = this.drag ? rangeFromDrag(this.drag.from, this.drag.to, t.sections.length) : this.shownRange();
    const r = t.average_radius_m;
    t.sections.forEach((sec, i) => {
      const inside = range !== null && i >= range[0] && i < range[1];
      const ball = new THREE.Mesh(
        new THREE.SphereGeometry(r * (inside ? 0.28 : 0.16), 12, 8),
        new THREE.MeshBasicMaterial({ color: inside ? SELECT_RGB : 0x333333, depthTest: false }),
      );
      ball.position.set(...sec.centre);
      ball.renderOrder = 3;
      this.rangeMarks.add(ball);
      if (inside && sec.points.length >= 6) {
        const g = new THREE.BufferGeometry();
        g.setAttribute("position", new THREE.Float32BufferAttribute(sec.points, 3));
        const loop = new THREE.LineLoop(g, new THREE.LineBasicMaterial({ color: SELECT_RGB, depthTest: false }));
        loop.renderOrder = 3;
        this.rangeMarks.add(loop);
      }
    });
    this.stage.requestRender();
  }

  private shownRange(): [number, number] | null {
    return this.pendingRange;
  }

  private tube(id: number | null): TubeJson | undefined {
    return id === null ? undefined : this.s.tubes.find((t) => t.id === id);
  }

  private selectTube(id: number | null): void {
    if (id === this.selectedTube && this.pendingRange !== null) {
      this.render();
      return;
    }
    this.selectedTube = id;
    const t = this.tube(id);
    const reg = this.currentRegion();
    if (reg && reg.tube === id) this.pendingRange = [...reg.sections];
    else this.pendingRange = t && t.sections.length >= 2 ? [0, t.sections.length] : null;
    this.drawRange();
    this.render();
  }

  // ---- pointer: hover, select, drag a range ---------------------------------------

  private pick(ev: PointerEvent): { face: number; point: THREE.Vector3 } | null {
    const ray = new THREE.Raycaster();
    ray.setFromCamera(this.stage.ndc(ev), this.stage.camera);
    (ray as unknown as { firstHitOnly: boolean }).firstHitOnly = true;
    const hit = ray.intersectObject(this.mesh, false)[0];
    if (!hit || hit.faceIndex === undefined || hit.faceIndex === null) return null;
    return { face: hit.faceIndex, point: hit.point };
  }

  private sectionAt(tube: TubeJson, p: THREE.Vector3): number {
    return nearestSection([p.x, p.y, p.z], tube.sections.map((s) => s.centre as Vec3));
  }

  private bindPointer(): void {
    const canvas = this.stage.canvas;
    const tip = document.getElementById("tip")!;
    let down: { x: number; y: number } | null = null;
    canvas.parentElement!.addEventListener(
      "pointerdown",
      (ev) => {
        down = { x: ev.clientX, y: ev.clientY };
        if (this.gizmo.axis !== null || this.gizmo.dragging) return; // the gizmo's drag
        const hit = this.pick(ev);
        const t = this.tube(this.selectedTube);
        if (hit && t && this.meshData.part[hit.face] === t.id && t.sections.length >= 2) {
          const i = this.sectionAt(t, hit.point);
          this.drag = { tube: t.id, from: i, to: i };
          this.stage.controls.enabled = false;
          canvas.setPointerCapture(ev.pointerId);
          this.drawRange();
        }
      },
      { capture: true },
    );
    canvas.addEventListener("pointermove", (ev) => {
      const hit = this.pick(ev);
      if (this.drag) {
        const t = this.tube(this.drag.tube)!;
        if (hit) {
          this.drag.to = this.sectionAt(t, hit.point);
          this.drawRange();
        }
        return;
      }
      if (!hit) {
        tip.hidden = true;
        return;
      }
      tip.hidden = false;
      tip.style.left = `${ev.offsetX + 14}px`;
      tip.style.top = `${ev.offsetY + 14}px`;
      tip.textContent = this.describe(this.meshData.part[hit.face]);
    });
    canvas.addEventListener("pointerleave", () => (tip.hidden = true));
    canvas.addEventListener("pointerup", (ev) => {
      const moved = down ? Math.hypot(ev.clientX - down.x, ev.clientY - down.y) : 0;
      if (this.drag) {
        const d = this.drag;
        this.drag = null;
        this.stage.controls.enabled = true;
        const t = this.tube(d.tube)!;
        if (d.from !== d.to) {
          this.pendingRange = rangeFromDrag(d.from, d.to, t.sections.length);
          this.render();
        }
        this.drawRange();
        return;
      }
      if (moved < 4 && this.gizmo.axis === null) {
        const hit = this.pick(ev);
        const part = hit ? this.meshData.part[hit.face] : -1;
        this.selectTube(part >= 0 ? part : null);
      }
    });
  }

  /** Where a world point is on the page, in CSS pixels (for scripted use). */
  screenOfPoint(p: Vec3): { x: number; y: number } {
    const v = new THREE.Vector3(...p).project(this.stage.camera);
    const r = this.stage.canvas.getBoundingClientRect();
    return { x: r.left + ((v.x + 1) / 2) * r.width, y: r.top + ((1 - v.y) / 2) * r.height };
  }

  /** The centre of the gizmo's picker for `axis` ("X", "Y", "Z"): on the page and in the world (scripted drags). */
  gizmoHandle(axis: string): { x: number; y: number; world: Vec3 } {
    const helper = this.gizmo.getHelper();
    helper.updateMatrixWorld(true);
    const picker = (this.gizmo as unknown as { _gizmo: { picker: Record<string, THREE.Object3D> } })._gizmo.picker[this.gizmo.mode];
    const handle = picker.children.find((c) => c.name === axis);
    if (!handle) throw new Error(`the gizmo has no ${axis} handle in ${this.gizmo.mode} mode`);
    const c = new THREE.Box3().setFromObject(handle).getCenter(new THREE.Vector3());
    return { ...this.screenOfPoint([c.x, c.y, c.z]), world: [c.x, c.y, c.z] };
  }

  /** Where section `index` of tube `id` is on the page, in CSS pixels (for scripted use). */
  screenOf(id: number, index: number): { x: number; y: number } {
    const c = this.tube(id)!.sections[index].centre;
    const p = new THREE.Vector3(...c).project(this.stage.camera);
    const r = this.stage.canvas.getBoundingClientRect();
    return { x: r.left + ((p.x + 1) / 2) * r.width, y: r.top + ((1 - p.y) / 2) * r.height };
  }

  /** Hover text of a part: kind, radius, length, sections, ends. */
  describe(part: number): string {
    const t = this.tube(part);
    if (!t) return "body";
    const ends = t.ends.map((e) => (e.touches === "body" ? `body ${e.touches_id}` : e.touches)).join(" / ");
    return (
      `tube ${t.id}: ${t.kind} · r ${formatReading(t.average_radius_m * 1000)} mm · ` +
      `length ${formatReading(t.length_m * 1000)} mm · ${t.sections.length} sections · ends ${ends}`
    );
  }

  // ---- keys, undo, save -------------------------------------------------------------

  private bindKeys(): void {
    window.addEventListener("keydown", (ev) => {
      const mod = ev.ctrlKey || ev.metaKey;
      if (mod && ev.key.toLowerCase() === "s") {
        ev.preventDefault();
        void this.save();
      } else if (mod && ev.key.toLowerCase() === "z" && !(ev.target instanceof HTMLInputElement)) {
        ev.preventDefault();
        if (ev.shiftKey) this.redo();
        else this.undo();
      }
    });
  }

  private edit(change: (o: SmartObjectJson) => void): void {
    const next = structuredClone(this.obj);
    change(next);
    this.obj = next;
    this.history.push(next);
    this.afterChange();
  }

  /** After an edit, undo or redo: panel, marks, a running animation preview, the grasp. */
  private afterChange(): void {
    if (this.anim) {
      const name = this.anim.name;
      this.previewAnimation(this.obj.animations.some((a) => a.name === name) ? name : null);
    }
    this.render();
    this.drawRange();
    this.drawMarkers();
    this.requestPreview();
  }

  undo(): void {
    this.obj = this.history.undo();
    this.afterHistory();
  }

  redo(): void {
    this.obj = this.history.redo();
    this.afterHistory();
  }

  private afterHistory(): void {
    if (this.region && !this.obj.grasp_regions.some((r) => r.name === this.region)) {
      this.region = this.obj.grasp_regions[0]?.name ?? null;
    }
    this.setIndex = 0;
    this.afterChange();
  }

  async save(): Promise<boolean> {
    const lost = this.unmatched.filter((u) => this.obj.grasp_regions.some((r) => r.name === u.name));
    this.unmatched = lost;
    if (lost.length) {
      setStatus(`not saved: region(s) ${lost.map((u) => u.name).join(", ")} no longer match a tube after the re-run; re-attach or delete them`, "error");
      this.render();
      return false;
    }
    setStatus("saving…");
    const r = await postJson<{ ok: boolean; path: string; problems: Problem[]; xml: string | null }>(
      "api/save",
      { object: this.obj },
      [422],
    );
    const box = document.getElementById("problems");
    if (box) box.replaceChildren();
    if (r.ok) {
      this.history.markSaved();
      setStatus(`saved ${r.path}`, "ok");
      this.render();
      return true;
    }
    setStatus(`not saved: ${r.problems.length} problem(s)`, "error");
    this.showProblems(r.problems, r.xml);
    return false;
  }

  private showProblems(problems: Problem[], xml: string | null): void {
    const box = document.getElementById("problems")!;
    const lines = xml ? xml.split("\n") : [];
    box.replaceChildren(
      ...problems.map((p) =>
        el(
          "div",
          { class: "problem" },
          el("b", { text: p.line > 0 ? `line ${p.line}, column ${p.column}: ` : "" }),
          p.message,
          p.line > 0 && lines[p.line - 1] ? el("pre", { text: lines[p.line - 1].trim() }) : null,
        ),
      ),
    );
  }

  // ---- regions and parameter sets -----------------------------------------------------

  private currentRegion(): RegionJson | undefined {
    return this.regionIn(this.obj);
  }

  private regionIn(o: SmartObjectJson): RegionJson | undefined {
    return o.grasp_regions.find((r) => r.name === this.region);
  }

  private currentSet(): ParamSetJson | undefined {
    const reg = this.currentRegion();
    return reg?.params[Math.min(this.setIndex, reg.params.length - 1)];
  }

  addRegion(name: string): void {
    const t = this.tube(this.selectedTube);
    if (!t) throw new Error("select a tube first (click it)");
    if (!isIdentifier(name)) throw new Error(`${JSON.stringify(name)} is not a name (a letter or _, then letters, digits, _)`);
    if (this.obj.grasp_regions.some((r) => r.name === name)) throw new Error(`a region ${name} exists already`);
    const range = this.pendingRange ?? [0, t.sections.length];
    this.region = name;
    this.setIndex = 0;
    this.edit((o) => {
      o.grasp_regions.push({ name, tube: t.id, sections: range, params: [structuredClone(this.s.default_param_set)], node: null, activities: [] });
    });
  }

  // ---- the live preview ----------------------------------------------------------------

  requestPreview(): void {
    if (this.previewBusy) {
      this.previewAgain = true;
      return;
    }
    void this.preview();
  }

  private async preview(): Promise<void> {
    const reg = this.currentRegion();
    const set = this.currentSet();
    if (!reg || !set) {
      this.showHand();
      return;
    }
    this.previewBusy = true;
    const side = set.hands[0] ?? "right";
    const hand = this.hand.preset ? { preset: this.hand.preset } : { length_m: this.hand.length_m, breadth_m: this.hand.breadth_m };
    const t0 = performance.now();
    const out = document.getElementById("preview-result");
    try {
      const r = await postJson<PreviewJson>("api/grasp", {
        tube: reg.tube,
        sections: reg.sections,
        params: set,
        hand,
        side,
        seed: set.seed + this.seedOffset,
      });
      if (r.success) await this.placeHand(r);
      else this.showHand();
      const ms = performance.now() - t0;
      this.previewTimes.push(ms);
      this.lastPreview = r;
      document.body.dataset.previews = String(this.previewTimes.length);
      if (out) out.replaceChildren(...this.previewLines(r, ms));
    } catch (e) {
      this.showHand();
      if (out) out.replaceChildren(el("div", { class: "error", text: (e as Error).message }));
    } finally {
      this.previewBusy = false;
      if (this.previewAgain) {
        this.previewAgain = false;
        setTimeout(() => this.requestPreview(), PREVIEW_GAP_MS);
      }
    }
  }

  private previewLines(r: PreviewJson, ms: number): HTMLElement[] {
    const lines: HTMLElement[] = [];
    if (r.success) {
      lines.push(el("div", { class: "ok", id: "preview-verdict", text: `${r.grasp_type} grasp · score ${r.score?.toFixed(2) ?? "–"}` }));
      lines.push(el("div", { text: `touching: ${r.touching.join(", ") || "none"}` }));
    } else {
      lines.push(el("div", { class: "error", id: "preview-verdict", text: `no grasp: ${r.reason ?? "unknown"}` }));
    }
    lines.push(el("div", { class: "dim", text: `${r.postures_tried} postures · search ${r.search_ms.toFixed(0)} ms · round trip ${ms.toFixed(0)} ms` }));
    return lines;
  }

  /** The skinned hand of a size: built once, then only its 16 bone matrices change. */
  private async handFor(r: PreviewJson): Promise<SkinnedHand> {
    const key = `${r.hand.length_m}|${r.hand.breadth_m}|${r.hand.side}`;
    let hand = this.hands.get(key);
    if (!hand) {
      const q = `length_m=${r.hand.length_m}&breadth_m=${r.hand.breadth_m}&side=${r.hand.side}`;
      hand = new SkinnedHand(await getJson<HandJson>(`api/hand?${q}`));
      this.hands.set(key, hand);
      this.stage.scene.add(hand.root);
    }
    return hand;
  }

  private async placeHand(r: PreviewJson): Promise<void> {
    const hand = await this.handFor(r);
    for (const h of this.hands.values()) h.root.visible = h === hand;
    hand.pose(r.skin_matrices!, r.capsule_states);
    hand.root.visible = this.anim === null; // an animation preview shows the object alone
    if (this.handMesh === null) {
      // The first hand: frame the object and the hand together.
      this.stage.scene.updateMatrixWorld(true);
      const box = new THREE.Box3().setFromObject(this.mesh).union(hand.box());
      this.stage.frame(box);
    }
    this.handMesh = hand;
    this.stage.requestRender();
  }

  private showHand(): void {
    if (this.handMesh) this.handMesh.root.visible = false;
    this.stage.requestRender();
  }

  // ---- re-running Plumber ----------------------------------------------------------------

  private async rerun(text: string): Promise<void> {
    const radii = text.split(/[ ,;]+/).filter((x) => x !== "").map((x) => parsePositive(x, "mm", "radius"));
    const regions = this.obj.grasp_regions.map((r) => ({ name: r.name, tube: r.tube, sections: r.sections }));
    await postJson("api/analyze", { radii_m: radii, regions });
    this.analysing = true;
    this.render();
    try {
      for (;;) {
        await new Promise((r) => setTimeout(r, 200));
        const bar = document.getElementById("analysis-progress") as HTMLProgressElement;
        const j = await getJson<{ state: string; done: number; total: number; message: string; error: string | null; session?: SessionJson; remap?: RemapJson[] }>(
          "api/analyze",
        );
        bar.max = Math.max(1, j.total);
        bar.value = j.done;
        setStatus(`Plumber: ${j.message} (${j.done}/${j.total})`);
        if (j.state === "failed") throw new Error(j.error ?? "the analysis failed");
        if (j.state === "cancelled") {
          setStatus("Plumber cancelled: the tubes are unchanged", "ok");
          return;
        }
        if (j.state === "done" && j.session) {
          this.s = j.session;
          const features = j.session.object!.features;
          const remap = j.remap ?? [];
          this.unmatched = remap.filter((r) => r.tube === null);
          // A region made while Plumber ran lies on the old tubes: it is flagged as well.
          for (const r of this.obj.grasp_regions) {
            if (!remap.some((x) => x.name === r.name)) {
              const message = `region ${r.name} (tube ${r.tube}, sections ${r.sections[0]}:${r.sections[1]}): made during the re-run, on the old tubes; re-attach it or delete it`;
              this.unmatched.push({ name: r.name, old_tube: r.tube, old_sections: r.sections, tube: null, sections: null, overlap: 0, message });
            }
          }
          this.remapNotes = remap.filter((r) => r.tube !== null).map((r) => r.message);
          this.edit((o) => {
            o.features = features;
            for (const r of remap) {
              const reg = o.grasp_regions.find((x) => x.name === r.name);
              if (reg && r.tube !== null && r.sections !== null) {
                reg.tube = r.tube;
                reg.sections = r.sections;
              }
            }
          });
          await this.loadMesh();
          this.drawTubes();
          this.selectedTube = null;
          this.selectTube(this.currentRegion()?.tube ?? null);
          const lost = this.unmatched.length ? `; ${this.unmatched.length} region(s) not carried over` : "";
          setStatus(`Plumber found ${this.s.tubes.length} tube(s)${lost}`, lost ? "error" : "ok");
          return;
        }
      }
    } finally {
      this.analysing = false;
      this.render();
    }
  }

  private async cancelRerun(): Promise<void> {
    await postJson("api/analyze/cancel", {});
    setStatus("Plumber: cancelling…");
  }

  // ---- the panel ---------------------------------------------------------------------------

  render(): void {
    const p = this.panel;
    const keepScroll = p.scrollTop;
    p.replaceChildren(
      this.fileBox(),
      this.legendBox(),
      this.regionBox(),
      this.paramsBox(),
      this.previewBox(),
      this.targetsBox(),
      this.nodesBox(),
      this.animationsBox(),
      this.slotsBox(),
      this.propertiesBox(),
      this.radiiBox(),
    );
    p.scrollTop = keepScroll;
    document.getElementById("title")!.textContent = `Handhold design · ${this.s.target}${this.history.dirty ? " •" : ""}`;
  }

  private fileBox(): HTMLElement {
    const save = el("button", { id: "save", text: "Save", title: "Ctrl+S" });
    save.onclick = () => void this.save();
    const undo = el("button", { id: "undo", text: "Undo", disabled: !this.history.canUndo });
    undo.onclick = () => this.undo();
    const redo = el("button", { id: "redo", text: "Redo", disabled: !this.history.canRedo });
    redo.onclick = () => this.redo();
    return section(
      `${this.obj.name} → ${this.s.target}`,
      el("div", { class: "row" }, save, undo, redo, el("span", { class: "dim", text: this.history.dirty ? "unsaved changes" : "saved" })),
      el("div", { id: "problems" }),
    );
  }

  private legendBox(): HTMLElement {
    const rows: HTMLElement[] = this.s.tubes.map((t) => {
      const b = el(
        "button",
        { class: `legend${t.id === this.selectedTube ? " on" : ""}`, "data-tube": t.id, title: this.describe(t.id) },
        el("span", { class: "swatch", style: `background:${t.colour}` }),
        `tube ${t.id}: ${t.kind}, r ${formatReading(t.average_radius_m * 1000)} mm`,
      );
      b.onclick = () => this.selectTube(t.id);
      return b;
    });
    rows.push(el("div", { class: "legend" }, el("span", { class: "swatch", style: `background:${this.s.body_colour}` }), "body"));
    const t = this.tube(this.selectedTube);
    const hint = t
      ? `Selected: ${this.describe(t.id)}. Drag along it to choose sections.`
      : "Click a tube (on the mesh or here) to select it.";
    return section("Parts", ...rows, el("p", { class: "dim", id: "selection", text: hint }));
  }

  private regionBox(): HTMLElement {
    const items = this.obj.grasp_regions.map((r) => {
      const b = el("button", { class: `chip${r.name === this.region ? " on" : ""}`, "data-region": r.name, text: `${r.name} (tube ${r.tube}, ${r.sections[0]}:${r.sections[1]})` });
      b.onclick = () => {
        this.region = r.name;
        this.setIndex = 0;
        this.selectedTube = null;
        this.selectTube(r.tube);
        this.requestPreview();
      };
      return b;
    });
    const name = el("input", { id: "region-name", placeholder: "name", value: freeName("Region", this.obj.grasp_regions.map((r) => r.name)), size: 10 });
    const add = el("button", { id: "add-region", text: "New region from selection" });
    const msg = el("div", { class: "error" });
    add.onclick = () => {
      try {
        this.addRegion(name.value.trim());
      } catch (e) {
        msg.textContent = (e as Error).message;
      }
    };
    const reg = this.currentRegion();
    const range = this.pendingRange;
    const sel = range && this.selectedTube !== null ? `selection: tube ${this.selectedTube}, sections ${range[0]}:${range[1]}` : "no selection";
    const body: (HTMLElement | null)[] = [
      el("div", { class: "chips" }, ...items),
      el("div", { class: "dim", id: "selection-range", text: sel }),
      el("div", { class: "row" }, name, add),
      msg,
    ];
    const lost = this.unmatched.find((u) => u.name === reg?.name);
    const tubeId = this.selectedTube;
    if (reg && range && tubeId !== null && (reg.tube !== tubeId || lost || range[0] !== reg.sections[0] || range[1] !== reg.sections[1])) {
      const other = reg.tube !== tubeId || lost ? `tube ${tubeId}, ` : "";
      const apply = el("button", { id: "apply-range", text: `Give ${reg.name} ${other}sections ${range[0]}:${range[1]}` });
      apply.onclick = () => {
        this.unmatched = this.unmatched.filter((u) => u.name !== reg.name);
        this.edit((o) => {
          const r = this.regionIn(o)!;
          r.tube = tubeId;
          r.sections = [...range];
        });
      };
      body.push(apply);
    }
    if (this.unmatched.length) {
      body.push(
        el("div", { class: "error", id: "unmatched" },
          el("b", { text: "Not carried over by the re-run (kept; re-attach each to a selection or delete it before saving):" }),
          ...this.unmatched.map((u) => el("div", { "data-unmatched": u.name, text: u.message })),
        ),
      );
    }
    if (this.remapNotes.length) body.push(el("div", { class: "dim", id: "remapped" }, ...this.remapNotes.map((t) => el("div", { text: t }))));
    if (reg) {
      const t = this.tube(reg.tube);
      const secs = el("input", { id: "region-sections", value: `${reg.sections[0]}:${reg.sections[1]}`, size: 6 });
      const err = el("span", { class: "error", id: "region-sections-error" });
      secs.onchange = () => {
        const m = /^\s*(\d+)\s*:\s*(\d+)\s*$/.exec(secs.value);
        const n = t?.sections.length ?? 0;
        if (!m || +m[1] >= +m[2] || +m[2] > n || +m[2] - +m[1] < 2) {
          err.textContent = `sections: expected START:STOP within 0:${n}, at least two`;
          return;
        }
        this.pendingRange = [+m[1], +m[2]];
        this.edit((o) => {
          this.regionIn(o)!.sections = [+m[1], +m[2]];
        });
      };
      const del = el("button", { id: "delete-region", text: "Delete region" });
      del.onclick = () => {
        const gone = reg.name;
        this.region = this.obj.grasp_regions.find((r) => r.name !== gone)?.name ?? null;
        this.unmatched = this.unmatched.filter((u) => u.name !== gone);
        this.edit((o) => {
          o.grasp_regions = o.grasp_regions.filter((r) => r.name !== gone);
        });
      };
      body.push(el("div", { class: "row" }, el("label", { text: "sections " }), secs, err, del));
      body.push(this.nodeChoice("moves with", "region-node", reg.node, (o, v) => (this.regionIn(o)!.node = v)));
    }
    return section("Grasp regions", ...body);
  }

  private field(
    label: string,
    id: string,
    text: string,
    apply: (value: string, set: ParamSetJson) => void,
    hint = "",
  ): HTMLElement {
    const input = el("input", { id, value: text, size: 12 });
    const err = el("span", { class: "error" });
    input.onchange = () => {
      try {
        const probe = structuredClone(this.currentSet()!);
        apply(input.value, probe);
        err.textContent = "";
        this.edit((o) => {
          const reg = this.regionIn(o)!;
          apply(input.value, reg.params[Math.min(this.setIndex, reg.params.length - 1)]);
        });
      } catch (e) {
        err.textContent = (e as Error).message;
        input.classList.add("bad");
      }
    };
    return el("label", { class: "field" }, el("span", { text: label }), input, el("span", { class: "dim", text: hint }), err);
  }

  private rangeField(label: string, id: string, key: "wrist_roll_rad" | "wrist_tilt_rad" | "spread_rad" | "wrist_position", unit: ScreenUnit, lo?: number, hi?: number): HTMLElement {
    const set = this.currentSet()!;
    return this.field(
      label,
      id,
      formatValueOrRange(set[key], unit),
      (v, s) => {
        s[key] = parseValueOrRange(v, unit, label, lo, hi);
      },
      unit === "1" ? "0..1" : unit === "deg" ? "°, or min..max" : unit,
    );
  }

  private choice<T extends string>(label: string, id: string, options: T[], value: T, apply: (v: T, s: ParamSetJson) => void): HTMLElement {
    const sel = el("select", { id }, ...options.map((o) => el("option", { value: o, text: o, selected: o === value })));
    sel.onchange = () =>
      this.edit((o) => {
        const reg = this.regionIn(o)!;
        apply(sel.value as T, reg.params[Math.min(this.setIndex, reg.params.length - 1)]);
      });
    return el("label", { class: "field" }, el("span", { text: label }), sel);
  }

  private paramsBox(): HTMLElement {
    const reg = this.currentRegion();
    const set = this.currentSet();
    if (!reg || !set) return section("Grasp parameters", el("p", { class: "dim", text: "Make or pick a region first." }));
    const tabs = reg.params.map((p, i) => {
      const b = el("button", { class: `chip${i === this.setIndex ? " on" : ""}`, text: p.name });
      b.onclick = () => {
        this.setIndex = i;
        this.render();
        this.requestPreview();
      };
      return b;
    });
    const addSet = el("button", { id: "add-set", text: "+ set" });
    addSet.onclick = () => {
      const name = freeName("set", reg.params.map((p) => p.name));
      this.edit((o) => {
        const r = this.regionIn(o)!;
        r.params.push({ ...structuredClone(set), name });
      });
      this.setIndex = reg.params.length;
      this.render();
    };
    const depth = this.field(
      "depth",
      "p-depth",
      set.depth === null ? "" : formatValueOrRange(set.depth, "1"),
      (v, s) => {
        s.depth = v.trim() === "" ? null : parseValueOrRange(v, "1", "depth", 0, 1);
      },
      "0 palm … 1 hook; empty: by grasp type",
    );
    const digits = DIGITS.map((d) => {
      const on = set.fingers !== "auto" && set.fingers.includes(d);
      const box = el("input", { type: "checkbox", "data-digit": d, checked: on, disabled: set.fingers === "auto" });
      box.onchange = () =>
        this.edit((o) => {
          const s = this.regionIn(o)!.params[this.setIndex];
          const now = s.fingers === "auto" ? [] : s.fingers.filter((x) => x !== d);
          if (box.checked) now.push(d);
          s.fingers = DIGITS.filter((x) => now.includes(x));
          if (s.fingers.length === 0) s.fingers = "auto";
        });
      return el("label", { class: "check" }, box, d);
    });
    const auto = el("input", { type: "checkbox", id: "p-fingers-auto", checked: set.fingers === "auto" });
    auto.onchange = () =>
      this.edit((o) => {
        this.regionIn(o)!.params[this.setIndex].fingers = auto.checked ? "auto" : ["thumb", "index", "middle", "ring", "little"];
      });
    const hands = (["left", "right"] as const).map((h) => {
      const box = el("input", { type: "checkbox", "data-hand": h, checked: set.hands.includes(h) });
      box.onchange = () =>
        this.edit((o) => {
          const s = this.regionIn(o)!.params[this.setIndex];
          const now = s.hands.filter((x) => x !== h);
          if (box.checked) now.push(h);
          s.hands = now.length ? (["left", "right"] as const).filter((x) => now.includes(x)) : [h === "left" ? "right" : "left"];
        });
      return el("label", { class: "check" }, box, h);
    });
    return section(
      `Grasp parameters · ${reg.name}`,
      el("div", { class: "chips" }, ...tabs, addSet),
      this.field("name", "p-name", set.name, (v, s) => {
        if (!isIdentifier(v)) throw new Error(`name: ${JSON.stringify(v)} is not a name`);
        if (reg.params.some((p, i) => p.name === v && i !== this.setIndex)) throw new Error(`name: ${v} is taken`);
        s.name = v;
      }),
      el("div", { class: "field" }, el("span", { text: "hands" }), ...hands),
      this.rangeField("wrist position", "p-wrist-position", "wrist_position", "1", 0, 1),
      this.rangeField("roll", "p-roll", "wrist_roll_rad", "deg"),
      this.rangeField("tilt", "p-tilt", "wrist_tilt_rad", "deg"),
      this.rangeField("spread", "p-spread", "spread_rad", "deg"),
      depth,
      this.field("touch tolerance", "p-tolerance", formatNumber(set.touch_tolerance_m * 1000), (v, s) => {
        s.touch_tolerance_m = parsePositive(v, "mm", "touch tolerance");
      }, "mm"),
      this.choice("thumb", "p-thumb", ["closed", "side"], set.thumb, (v, s) => (s.thumb = v)),
      this.choice("grasp type", "p-grasp-type", ["auto", "power", "hook", "pinch"], set.grasp_type, (v, s) => (s.grasp_type = v)),
      el("div", { class: "field" }, el("span", { text: "fingers" }), el("label", { class: "check" }, auto, "auto"), ...digits),
      this.field("max postures", "p-max-postures", String(set.max_postures), (v, s) => {
        const n = Number(v);
        if (!Number.isInteger(n) || n < 1) throw new Error("max postures: a whole number >= 1");
        s.max_postures = n;
      }),
      this.field("seed", "p-seed", String(set.seed), (v, s) => {
        const n = Number(v);
        if (!Number.isInteger(n) || n < 0 || n >= 2 ** 32) throw new Error("seed: a whole number 0 … 2^32-1");
        s.seed = n;
      }),
    );
  }

  private previewBox(): HTMLElement {
    const presets = Object.keys(this.s.hand_presets);
    const sel = el("select", { id: "hand-preset" }, ...presets.map((p) => el("option", { value: p, text: p, selected: p === this.hand.preset })), el("option", { value: "", text: "custom size", selected: this.hand.preset === null }));
    const len = el("input", { id: "hand-length", value: formatNumber(this.hand.length_m * 1000), size: 5 });
    const br = el("input", { id: "hand-breadth", value: formatNumber(this.hand.breadth_m * 1000), size: 5 });
    const err = el("span", { class: "error" });
    sel.onchange = () => {
      if (sel.value) {
        const [l, b] = this.s.hand_presets[sel.value];
        this.hand = { preset: sel.value, length_m: l, breadth_m: b };
      } else this.hand = { ...this.hand, preset: null };
      this.render();
      this.requestPreview();
    };
    const size = () => {
      try {
        this.hand = { preset: null, length_m: parsePositive(len.value, "mm", "hand length"), breadth_m: parsePositive(br.value, "mm", "hand breadth") };
        this.render();
        this.requestPreview();
      } catch (e) {
        err.textContent = (e as Error).message;
      }
    };
    len.onchange = size;
    br.onchange = size;
    const another = el("button", { id: "another", text: "Another one" });
    another.onclick = () => {
      this.seedOffset += 1;
      this.requestPreview();
    };
    const result = el("div", { id: "preview-result" });
    if (this.lastPreview) result.append(...this.previewLines(this.lastPreview, this.previewTimes.at(-1) ?? 0));
    return section(
      "Live grasp preview",
      el("div", { class: "row" }, sel, len, el("span", { text: "×" }), br, el("span", { class: "dim", text: "mm" }), err),
      el("div", { class: "row" }, another, el("span", { class: "dim", text: `seed +${this.seedOffset}` })),
      result,
    );
  }

  private analysing = false;

  private radiiBox(): HTMLElement {
    const text = el("input", { id: "radii", value: this.s.radii_m.map((r) => formatNumber(r * 1000)).join(", "), size: 28 });
    const run = el("button", { id: "rerun", text: "Re-run Plumber", disabled: this.analysing });
    const cancel = el("button", { id: "cancel-rerun", text: "Cancel", disabled: !this.analysing });
    cancel.onclick = () => {
      this.cancelRerun().catch((e: unknown) => (err.textContent = (e as Error).message));
    };
    const err = el("div", { class: "error" });
    run.onclick = () => {
      err.textContent = "";
      this.rerun(text.value).catch((e: unknown) => {
        err.textContent = e instanceof ApiError || e instanceof Error ? e.message : String(e);
        setStatus("Plumber failed", "error");
      });
    };
    const bar = document.getElementById("analysis-progress") as HTMLProgressElement | null;
    return section(
      "Plumber radii (mm)",
      el("div", { class: "row" }, text, run, cancel),
      el("progress", { id: "analysis-progress", value: bar?.value ?? 0, max: bar?.max ?? 1 }),
      el("div", { class: "dim", text: "A re-run carries each grasp region over to the new tube holding most of its sections." }),
      err,
    );
  }
}

/** Resolves once the frame requested now has been drawn. */
export function drawn(): Promise<void> {
  return new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(() => r())));
}

export async function startDesign(
  stage: Stage,
  panel: HTMLElement,
  s: SessionJson,
  mesh: Promise<ArrayBuffer | null>,
): Promise<DesignPage> {
  const page = new DesignPage(stage, s, panel, mesh);
  (window as unknown as { handhold: DesignPage }).handhold = page;
  await page.start();
  return page;
}
