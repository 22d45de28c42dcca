// The viewer: plays the animations of a glTF/GLB (a run, a grasp, an object export) or
// of a smart object (its nodes and rotate/translate/keyframes animations), with play,
// pause, scrub, speed, loop, event markers from the file's extras, and camera follow.

import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { fileUrl, getBytes } from "./api";
import { el, section, setStatus } from "./dom";
import { objectClips } from "./objanim";
import { buildObjectScene } from "./objscene";
import { Stage } from "./stage";
import { eventsFromGltf, formatTime, markerFraction, type TimelineEvent } from "./timeline";
import type { SessionJson } from "./types";
import { decodeMesh } from "./wire";

const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 4];

export class Viewer {
  private root = new THREE.Group();
  private mixer: THREE.AnimationMixer | null = null;
  private clips: THREE.AnimationClip[] = [];
  private action: THREE.AnimationAction | null = null;
  private events: TimelineEvent[] = [];
  private playing = false;
  private speed = 1;
  private loop = true;
  private follow: THREE.Object3D | null = null;
  private followLast = new THREE.Vector3();
  private file = "";

  constructor(
    private readonly stage: Stage,
    private readonly s: SessionJson,
    private readonly panel: HTMLElement,
    private readonly bar: HTMLElement,
    private readonly meshBytes: Promise<ArrayBuffer | null>,
  ) {
    stage.scene.add(this.root);
    stage.onFrame((dt) => this.tick(dt));
  }

  async start(): Promise<void> {
    if (this.s.object) await this.openObject();
    else await this.openGlb(this.s.files.includes(this.s.target) ? this.s.target : this.s.files[0]);
  }

  private reset(): void {
    this.root.clear();
    this.mixer = null;
    this.action = null;
    this.follow = null;
    this.playing = false;
  }

  private async openObject(): Promise<void> {
    this.reset();
    const obj = this.s.object!;
    const d = decodeMesh((await this.meshBytes) ?? (await getBytes("api/mesh")));
    buildObjectScene(obj, d, this.root);
    this.file = this.s.target;
    this.clips = objectClips(obj);
    this.events = [];
    this.afterLoad();
  }

  async openGlb(path: string): Promise<void> {
    this.reset();
    setStatus(`loading ${path}…`);
    const gltf = await new GLTFLoader().loadAsync(fileUrl(path));
    this.root.add(gltf.scene);
    this.file = path;
    this.clips = gltf.animations;
    this.events = eventsFromGltf(gltf.parser.json);
    this.afterLoad();
  }

  private afterLoad(): void {
    this.mixer = new THREE.AnimationMixer(this.root);
    this.root.updateMatrixWorld(true);
    // Frame what has a surface (not the helpers); the grid goes at the floor.
    const box = new THREE.Box3();
    this.root.traverse((o) => {
      if ((o as THREE.Mesh).isMesh && !o.parent?.name.startsWith("position ")) box.expandByObject(o);
    });
    const floor = Math.min(box.min.y, ...(this.s.object?.positions.map((p) => p.position[1]) ?? []));
    if (!box.isEmpty()) this.stage.frame(box, floor);
    this.choose(0);
    setStatus(`${this.file}: ${this.clips.length} animation(s), ${this.events.length} event(s)`, "ok");
    document.body.dataset.ready = "1";
  }

  choose(i: number): void {
    if (!this.mixer) return;
    this.mixer.stopAllAction();
    const clip = this.clips[i];
    this.action = clip ? this.mixer.clipAction(clip) : null;
    if (this.action) {
      this.action.setLoop(this.loop ? THREE.LoopRepeat : THREE.LoopOnce, Infinity);
      this.action.clampWhenFinished = true;
      this.action.play();
      this.action.paused = !this.playing;
    }
    this.seek(0);
    this.render();
  }

  get duration(): number {
    return this.action?.getClip().duration ?? 0;
  }

  get time(): number {
    return this.action?.time ?? 0;
  }

  seek(t: number): void {
    if (!this.mixer || !this.action) return;
    this.action.time = Math.min(Math.max(0, t), this.duration);
    this.mixer.update(0);
    this.updateTimeline();
    this.stage.requestRender();
  }

  play(on: boolean): void {
    this.playing = on && this.action !== null;
    if (this.action) {
      if (this.playing && !this.loop && this.action.time >= this.duration) this.action.reset();
      this.action.paused = !this.playing;
      this.action.enabled = true;
    }
    this.stage.animating = this.playing;
    this.stage.requestRender();
    const b = document.getElementById("play");
    if (b) b.textContent = this.playing ? "Pause" : "Play";
  }

  private tick(dt: number): void {
    if (this.mixer && this.playing) {
      this.mixer.update(dt * this.speed);
      if (!this.loop && this.action && this.action.time >= this.duration) this.play(false);
      this.updateTimeline();
    }
    if (this.follow) {
      const p = this.follow.getWorldPosition(new THREE.Vector3());
      const delta = p.clone().sub(this.followLast);
      this.stage.camera.position.add(delta);
      this.stage.controls.target.add(delta);
      this.followLast.copy(p);
    }
  }

  private updateTimeline(): void {
    const scrub = document.getElementById("scrub") as HTMLInputElement | null;
    if (scrub) scrub.value = String(this.time);
    const t = document.getElementById("clock");
    if (t) t.textContent = `${formatTime(this.time)} / ${formatTime(this.duration)}`;
    document.body.dataset.time = this.time.toFixed(3);
  }

  private followCandidates(): THREE.Object3D[] {
    const out: THREE.Object3D[] = [];
    this.root.traverse((o) => {
      if ((o as THREE.SkinnedMesh).isSkinnedMesh && o.parent) out.push(o.parent);
      else if (o.parent === this.root || o.parent?.parent === this.root) if (o.name) out.push(o);
    });
    return [...new Set(out)].filter((o) => o.name);
  }

  render(): void {
    const clipSel = el("select", { id: "clip" }, ...this.clips.map((c, i) => el("option", { value: i, text: `${c.name || `animation ${i}`} (${c.duration.toFixed(2)} s)` })));
    clipSel.value = String(this.action ? this.clips.indexOf(this.action.getClip()) : 0);
    clipSel.onchange = () => this.choose(Number(clipSel.value));
    const files = this.s.files.length > 1 || (this.s.files.length === 1 && this.s.object)
      ? el("select", { id: "file" }, ...this.s.files.map((f) => el("option", { value: f, text: f, selected: f === this.file })))
      : null;
    if (files) files.onchange = () => void this.openGlb(files.value);
    const who = el("select", { id: "follow" }, el("option", { value: "", text: "free camera" }), ...this.followCandidates().map((o) => el("option", { value: o.uuid, text: o.name })));
    who.onchange = () => {
      this.follow = this.followCandidates().find((o) => o.uuid === who.value) ?? null;
      if (this.follow) this.followLast.copy(this.follow.getWorldPosition(new THREE.Vector3()));
    };
    const list = this.events.map((e) => {
      const b = el("button", { class: "chip", text: `${formatTime(e.time_s)} ${e.name}${e.detail ? ` (${e.detail})` : ""}` });
      b.onclick = () => this.seek(e.time_s);
      return b;
    });
    this.panel.replaceChildren(
      section(`Viewer · ${this.file}`, files, el("label", { class: "field" }, el("span", { text: "animation" }), clipSel), el("label", { class: "field" }, el("span", { text: "camera" }), who)),
      section(`Events (${this.events.length})`, ...(list.length ? list : [el("p", { class: "dim", text: "this file has no events in its extras" })])),
    );
    this.renderBar();
  }

  private renderBar(): void {
    const bar = this.bar;
    bar.hidden = false;
    const play = el("button", { id: "play", text: this.playing ? "Pause" : "Play" });
    play.onclick = () => this.play(!this.playing);
    const scrub = el("input", { id: "scrub", type: "range", min: 0, max: this.duration || 1, step: 0.001, value: this.time });
    scrub.oninput = () => this.seek(Number(scrub.value));
    const speed = el("select", { id: "speed" }, ...SPEEDS.map((x) => el("option", { value: x, text: `${x}×`, selected: x === this.speed })));
    speed.onchange = () => (this.speed = Number(speed.value));
    const loop = el("input", { id: "loop", type: "checkbox", checked: this.loop });
    loop.onchange = () => {
      this.loop = loop.checked;
      this.action?.setLoop(this.loop ? THREE.LoopRepeat : THREE.LoopOnce, Infinity);
    };
    const markers = el("div", { class: "markers" });
    for (const e of this.events) {
      const f = markerFraction(e.time_s, this.duration);
      const m = el("button", { class: "marker", "data-event": e.name, style: `left:${(f * 100).toFixed(3)}%`, title: `${e.name} at ${formatTime(e.time_s)}` }, el("span", { text: e.name }));
      m.onclick = () => this.seek(e.time_s);
      markers.append(m);
    }
    bar.replaceChildren(
      play,
      el("div", { class: "track" }, markers, scrub),
      el("span", { id: "clock", text: `${formatTime(this.time)} / ${formatTime(this.duration)}` }),
      speed,
      el("label", { class: "check" }, loop, "loop"),
    );
  }
}

export async function startViewer(
  stage: Stage,
  panel: HTMLElement,
  bar: HTMLElement,
  s: SessionJson,
  mesh: Promise<ArrayBuffer | null>,
): Promise<Viewer> {
  const v = new Viewer(stage, s, panel, bar, mesh);
  (window as unknown as { handhold: Viewer }).handhold = v;
  await v.start();
  return v;
}
