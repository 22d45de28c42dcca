// The 3D view both pages share: renderer, camera with orbit/pan/zoom, lights, a ground
// grid, framing, and one render per change (plus every frame while something plays).

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

export class Stage {
  readonly renderer: THREE.WebGLRenderer;
  readonly scene = new THREE.Scene();
  readonly camera = new THREE.PerspectiveCamera(35, 1, 0.001, 100);
  readonly controls: OrbitControls;
  readonly grid: THREE.GridHelper;
  private frameHooks: ((dt: number) => void)[] = [];
  private clock = new THREE.Clock();
  private pending = false;
  animating = false;

  constructor(readonly canvas: HTMLCanvasElement) {
    performance.mark("stage-start");
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
    performance.mark("renderer");
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.scene.background = new THREE.Color(0xf4f3f0);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8d8a85, 1.6));
    const key = new THREE.DirectionalLight(0xffffff, 1.6);
    key.position.set(1, 2, 1.5);
    this.camera.add(key);
    this.scene.add(this.camera);
    this.grid = new THREE.GridHelper(1, 10, 0xb8b5ae, 0xdad7d0);
    this.scene.add(this.grid);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.enableDamping = false;
    this.controls.addEventListener("change", () => this.requestRender());
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement!);
    this.resize();
  }

  resize(): void {
    const el = this.canvas.parentElement!;
    const w = Math.max(1, el.clientWidth);
    const h = Math.max(1, el.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  /** Look at `box` from the product-shot angle (front-right, a little above). */
  frame(box: THREE.Box3, floorY = box.min.y): void {
    const size = box.getSize(new THREE.Vector3()).length() || 1;
    const centre = box.getCenter(new THREE.Vector3());
    const dir = new THREE.Vector3(0.55, 0.45, 0.75).normalize();
    const dist = size / (2 * Math.tan(THREE.MathUtils.degToRad(this.camera.fov / 2))) * 1.05;
    this.camera.position.copy(centre).addScaledVector(dir, dist);
    this.camera.near = dist / 100;
    this.camera.far = dist * 100;
    this.camera.updateProjectionMatrix();
    this.controls.target.copy(centre);
    this.controls.update();
    const step = 10 ** Math.floor(Math.log10(size / 2));
    this.grid.scale.setScalar(step * 10);
    this.grid.position.set(centre.x, floorY, centre.z);
    this.requestRender();
  }

  onFrame(hook: (dt: number) => void): void {
    this.frameHooks.push(hook);
  }

  requestRender(): void {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => this.tick());
  }

  private tick(): void {
    this.pending = false;
    const dt = this.clock.getDelta();
    for (const h of this.frameHooks) h(dt);
    this.renderer.render(this.scene, this.camera);
    if (this.animating) this.requestRender();
  }

  /** Pointer position in normalised device coordinates. */
  ndc(ev: PointerEvent | MouseEvent): THREE.Vector2 {
    const r = this.canvas.getBoundingClientRect();
    return new THREE.Vector2(((ev.clientX - r.left) / r.width) * 2 - 1, -((ev.clientY - r.top) / r.height) * 2 + 1);
  }
}

/** A triangle mesh with one flat colour per face (three.js colours per vertex: unindexed). */
export function faceColouredGeometry(
  positions: Float32Array,
  indices: Uint32Array,
  rgb: Uint8Array,
): THREE.BufferGeometry {
  const m = indices.length / 3;
  const pos = new Float32Array(m * 9);
  const col = new Float32Array(m * 9);
  for (let f = 0; f < m; f++) {
    const r = rgb[3 * f] / 255;
    const g = rgb[3 * f + 1] / 255;
    const b = rgb[3 * f + 2] / 255;
    for (let k = 0; k < 3; k++) {
      const v = indices[3 * f + k];
      const o = 9 * f + 3 * k;
      pos[o] = positions[3 * v];
      pos[o + 1] = positions[3 * v + 1];
      pos[o + 2] = positions[3 * v + 2];
      col[o] = r;
      col[o + 1] = g;
      col[o + 2] = b;
    }
  }
  const geo = new THREE.BufferGeometry();
  geo.setAttribute("position", new THREE.BufferAttribute(pos, 3));
  geo.setAttribute("color", new THREE.BufferAttribute(col, 3));
  geo.computeVertexNormals();
  geo.computeBoundingBox();
  geo.computeBoundingSphere();
  return geo;
}

/** sRGB colours given as bytes, for vertex-colour materials (three works in linear). */
export function srgbToLinear(geo: THREE.BufferGeometry): void {
  const c = geo.getAttribute("color") as THREE.BufferAttribute;
  const tmp = new THREE.Color();
  for (let i = 0; i < c.count; i++) {
    tmp.setRGB(c.getX(i), c.getY(i), c.getZ(i), THREE.SRGBColorSpace);
    c.setXYZ(i, tmp.r, tmp.g, tmp.b);
  }
  c.needsUpdate = true;
}
