// The 3D view: three.js's WebGPURenderer (WebGL2 where WebGPU is missing), orbit controls, the
// observed points, the model at its start pose (grey wireframe) and at the registered pose
// (solid), and a transform gizmo to correct the pose by hand.
//
// Everything lives in the camera frame of the capture (OpenCV: +X right, +Y down, +Z forward)
// under one group turned by 180° about X, so three's camera (looking down −Z, +Y up) sees the
// scene as the sensor did from the origin.
import * as THREE from "three/webgpu";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { TransformControls } from "three/addons/controls/TransformControls.js";

export interface MeshData {
  vertices: Float32Array;
  triangles: Uint32Array;
}

export class View {
  private static cube = new THREE.BoxGeometry(1, 1, 1);
  private static pointMaterial = new THREE.MeshBasicMaterial({ color: 0x5ad1ff });
  readonly renderer: THREE.WebGPURenderer;
  private scene = new THREE.Scene();
  private camera: THREE.PerspectiveCamera;
  private controls: OrbitControls;
  private gizmo: TransformControls;
  private root = new THREE.Group();
  private observed: THREE.InstancedMesh | null = null;
  private before: THREE.Mesh | null = null;
  private after: THREE.Mesh | null = null;
  private matches: THREE.LineSegments | null = null;
  private static matchMaterial = new THREE.LineBasicMaterial({ color: 0x7cff8a, transparent: true, opacity: 0.8 });
  private onGizmo: ((cameraFromModel: Float32Array) => void) | null = null;
  /** The element drawn into and listening to the pointer: the renderer's canvas, or — when
   * WebGPU renders offscreen — a 2D canvas each frame is copied into. */
  private surface: HTMLCanvasElement;
  /** Readback presentation: the render target WebGPU draws into and the 2D context shown. */
  private readback: { target: THREE.RenderTarget; ctx: CanvasRenderingContext2D } | null = null;

  private constructor(private el: HTMLElement, renderer: THREE.WebGPURenderer, offscreen: boolean) {
    this.renderer = renderer;
    this.surface = renderer.domElement;
    if (offscreen) {
      const canvas = document.createElement("canvas");
      const ctx = canvas.getContext("2d");
      if (ctx) {
        const target = new THREE.RenderTarget(1, 1);
        this.surface = canvas;
        this.readback = { target, ctx };
      }
    }
    el.appendChild(this.surface);
    this.camera = new THREE.PerspectiveCamera(45, 1, 1, 10000);
    this.root.rotation.x = Math.PI;
    this.scene.add(this.root);
    this.scene.background = new THREE.Color(0x10151d);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(0, 0, 1);
    this.scene.add(sun);
    this.controls = new OrbitControls(this.camera, this.surface);
    this.gizmo = new TransformControls(this.camera, this.surface);
    this.gizmo.setSize(0.8);
    this.gizmo.addEventListener("dragging-changed", (e: { value: unknown }) => {
      this.controls.enabled = !e.value;
    });
    this.gizmo.addEventListener("objectChange", () => {
      if (this.after && this.onGizmo) {
        this.after.updateMatrix();
        this.onGizmo(new Float32Array(this.after.matrix.elements));
      }
    });
    this.scene.add(this.gizmo.getHelper());
    window.addEventListener("keydown", (e) => {
      // Typing an "r" or a "t" into a form field is not a gizmo command.
      if (View.isFormField(e.target)) return;
      if (e.key === "r") this.gizmo.setMode("rotate");
      if (e.key === "t") this.gizmo.setMode("translate");
    });
    new ResizeObserver(() => this.resize()).observe(el);
    this.controls.addEventListener("change", () => this.requestRender());
    this.gizmo.addEventListener("change", () => this.requestRender());
    this.resize();
  }

  private static isFormField(t: EventTarget | null): boolean {
    return t instanceof HTMLInputElement || t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement ||
      (t instanceof HTMLElement && t.isContentEditable);
  }

  private pending = false;

  /**
   * Draws one frame at the next animation frame. The view renders on demand (a change of the
   * camera, the gizmo or the content), not in a loop: a software adapter (SwiftShader) takes
   * long for tens of thousands of instanced points, and a still view costs nothing.
   */
  requestRender() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      void this.draw();
    });
  }

  /** Linear 8-bit → sRGB 8-bit. */
  private static toSrgb = Uint8Array.from({ length: 256 }, (_, i) => {
    const c = i / 255;
    const s = c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055;
    return Math.round(255 * s);
  });

  private drawing: Promise<void> | null = null;
  private redraw = false;

  /** One frame: on the canvas, or into the render target and copied to the 2D canvas (one
   * copy in flight at a time; a request meanwhile draws once more after it). */
  private async draw(): Promise<void> {
    const rb = this.readback;
    if (!rb) {
      this.renderer.render(this.scene, this.camera);
      return;
    }
    if (this.drawing) {
      this.redraw = true;
      return this.drawing;
    }
    this.drawing = (async () => {
      do {
        this.redraw = false;
        const { width: w, height: h } = rb.target;
        const px = await View.renderPixels(this.renderer, this.scene, this.camera, rb.target);
        // A render target holds linear colour; the canvas shows sRGB.
        const rgba = new Uint8ClampedArray(w * h * 4);
        for (let i = 0; i < rgba.length; i++) rgba[i] = (i & 3) === 3 ? px[i] : View.toSrgb[px[i]];
        rb.ctx.putImageData(new ImageData(rgba, w, h), 0, 0);
      } while (this.redraw);
    })();
    try {
      await this.drawing;
    } finally {
      this.drawing = null;
    }
  }

  /** Renders now and counts the pixels in the observed points' colour (for tests). */
  async litPixels(): Promise<number> {
    await this.draw();
    const c = this.surface;
    const copy = Object.assign(document.createElement("canvas"), { width: c.width, height: c.height });
    const g = copy.getContext("2d");
    if (!g) return 0;
    g.drawImage(c, 0, 0);
    const d = g.getImageData(0, 0, copy.width, copy.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i + 2] > 150 && d[i] < 150 && d[i + 1] > 120) n++;
    return n;
  }

  /** Why the view runs on WebGL2 although WebGPU exists (null: it does not, or it runs on WebGPU). */
  static fallbackReason: string | null = null;

  /** How frames reach the page: "canvas" (WebGPU or WebGL2 presenting to their canvas) or
   * "readback" (WebGPU renders offscreen and each frame is copied into a 2D canvas). */
  static presentation: "canvas" | "readback" = "canvas";

  static async create(el: HTMLElement): Promise<View> {
    let renderer = await View.checkedWebGPU();
    let offscreen = false;
    if (!renderer && View.fallbackReason) {
      renderer = await View.checkedOffscreenWebGPU();
      offscreen = renderer !== null;
      if (offscreen) View.presentation = "readback";
    }
    if (!renderer) {
      renderer = new THREE.WebGPURenderer({ antialias: true, forceWebGL: true });
      await renderer.init();
    }
    return new View(el, renderer, offscreen);
  }

  /**
   * A fresh WebGPURenderer that draws into a render target and reads it back, or null when
   * that fails too. Headless Chromium's SwiftShader adapter renders and reads textures but
   * cannot present to a WebGPU canvas ("A valid external Instance reference no longer
   * exists" on the canvas texture): there the view stays on WebGPU and copies each frame.
   */
  private static async checkedOffscreenWebGPU(): Promise<THREE.WebGPURenderer | null> {
    const renderer = new THREE.WebGPURenderer({ antialias: true });
    try {
      await renderer.init();
      const watched = View.watchedDevice(renderer);
      if (!watched) return null;
      const target = new THREE.RenderTarget(8, 8);
      const scene = new THREE.Scene();
      scene.background = new THREE.Color(0xff8000);
      const px = await View.renderPixels(renderer, scene, new THREE.PerspectiveCamera(45, 1, 0.1, 10), target);
      target.dispose();
      const lost = watched.lost();
      if (lost || px[0] < 200 || px[2] > 60) {
        View.fallbackReason += `; offscreen WebGPU failed too (${lost ?? `read ${Array.from(px.slice(0, 4))}`})`;
        renderer.dispose();
        return null;
      }
      return renderer;
    } catch (e) {
      View.fallbackReason += `; offscreen WebGPU failed too (${String((e as Error)?.message ?? e)})`;
      renderer.dispose();
      return null;
    }
  }

  /**
   * three's WebGPURenderer after one test frame, or null when its WebGPU device is lost
   * meanwhile (then every later buffer creation fails and the view would stay black: seen
   * with headless Chromium's SwiftShader adapter, where the device is destroyed within a
   * second of its first frames).
   */
  private static async checkedWebGPU(): Promise<THREE.WebGPURenderer | null> {
    const renderer = new THREE.WebGPURenderer({ antialias: true });
    try {
      await renderer.init();
    } catch (e) {
      View.fallbackReason = `WebGPU did not initialise (${String((e as Error)?.message ?? e)})`;
      return null;
    }
    const watched = View.watchedDevice(renderer);
    if (!watched) return renderer;
    let failed: string | null = null;
    const lost = () => watched.lost() ?? failed;
    const scene = new THREE.Scene();
    scene.add(new THREE.Mesh(new THREE.BoxGeometry(1, 1, 1), new THREE.MeshStandardMaterial()));
    scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 1));
    const camera = new THREE.PerspectiveCamera(45, 1, 0.1, 10);
    camera.position.z = 3;
    renderer.setSize(16, 16, false);
    for (let i = 0; i < 3 && !lost(); i++) {
      try {
        renderer.render(scene, camera);
        await watched.device.queue.onSubmittedWorkDone();
      } catch (e) {
        failed = String((e as Error)?.message ?? e);
      }
      await new Promise((r) => setTimeout(r, 250));
    }
    if (!lost()) return renderer;
    renderer.dispose();
    View.fallbackReason = `the WebGPU device was lost (${lost()})`;
    renderer.setAnimationLoop(null);
    return null;
  }

  /** The WebGPU device of an initialised renderer and why it was lost, if it was (null: the
   * renderer is not on WebGPU). */
  private static watchedDevice(renderer: THREE.WebGPURenderer): { device: GPUDevice; lost: () => string | null } | null {
    const backend = renderer.backend as { isWebGPUBackend?: boolean; device?: GPUDevice };
    const device = backend.device;
    if (!backend.isWebGPUBackend || !device) return null;
    let lost: string | null = null;
    device.lost.then((info) => (lost = `${info.reason}: ${info.message}`));
    // three calls popErrorScope without a catch (WebGPUPipelineUtils): once the device is lost
    // the promise rejects ("Instance dropped in popErrorScope") and would escape as an
    // unhandled rejection on every page load. Such a rejection is a loss: record it and
    // report no validation error, so the caller falls back as it does for a lost device.
    const pop = device.popErrorScope.bind(device);
    device.popErrorScope = () =>
      pop().catch((e: unknown) => {
        lost ??= `popErrorScope failed: ${String((e as Error)?.message ?? e)}`;
        return null;
      });
    return { device, lost: () => lost };
  }

  /** `scene` drawn into `target` and read back: its linear RGBA bytes, tightly packed. */
  private static async renderPixels(
    renderer: THREE.WebGPURenderer,
    scene: THREE.Scene,
    camera: THREE.Camera,
    target: THREE.RenderTarget,
  ): Promise<Uint8Array> {
    renderer.setRenderTarget(target);
    renderer.render(scene, camera);
    renderer.setRenderTarget(null);
    return (await renderer.readRenderTargetPixelsAsync(target, 0, 0, target.width, target.height)) as Uint8Array;
  }

  /** Whether the renderer runs on WebGPU (false: three's WebGL2 fallback). */
  get isWebGPU(): boolean {
    return Boolean((this.renderer.backend as { isWebGPUBackend?: boolean }).isWebGPUBackend);
  }

  private resize() {
    const w = Math.max(this.el.clientWidth, 1);
    const h = Math.max(this.el.clientHeight, 1);
    this.renderer.setSize(w, h, false);
    if (this.readback) {
      this.readback.target.setSize(w, h);
      this.surface.width = w;
      this.surface.height = h;
    }
    this.surface.style.width = "100%";
    this.surface.style.height = "100%";
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestRender();
  }

  /** At most this many observed points are drawn (evenly thinned beyond). */
  static readonly MAX_DRAWN_POINTS = 20_000;

  /**
   * The observed points (camera frame), as small instanced cubes (WebGPU has no point size)
   * sized from the points' own spacing. `fyOverHeight` (a depth capture's fy / image height):
   * the view looks from the sensor, the origin, with the sensor's field of view; without it
   * (a point cloud, whose frame need not have the sensor at the origin — a model file, a scan)
   * it frames the points' bounding box from its −Z side.
   */
  setObserved(all: Float32Array, fyOverHeight?: number) {
    // The old instances are only removed: disposing a geometry that three's WebGPU backend
    // has drawn throws in r187 ("Invalid unregisterToken"), so one unit cube is shared.
    if (this.observed) this.root.remove(this.observed);
    const stride = Math.max(1, Math.ceil(all.length / 3 / View.MAX_DRAWN_POINTS));
    const points = stride === 1 ? all : all.filter((_, i) => Math.floor(i / 3) % stride === 0);
    const n = points.length / 3;
    const box = new THREE.Box3();
    const p = new THREE.Vector3();
    for (let i = 0; i < n; i++) box.expandByPoint(p.set(points[3 * i], points[3 * i + 1], points[3 * i + 2]));
    const radius = n ? Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6) : 1;
    const s = View.pointSize(points, radius);
    const size = new THREE.Vector3(s, s, s);
    const inst = new THREE.InstancedMesh(View.cube, View.pointMaterial, Math.max(n, 1));
    const m = new THREE.Matrix4();
    const q = new THREE.Quaternion();
    const c = new THREE.Vector3();
    for (let i = 0; i < n; i++) {
      m.compose(p.set(points[3 * i], points[3 * i + 1], points[3 * i + 2]), q, size);
      inst.setMatrixAt(i, m);
      c.addScaledVector(p, 1 / n);
    }
    inst.count = n;
    inst.instanceMatrix.needsUpdate = true;
    this.observed = inst;
    this.observedInfo = { points, pointSize: s, radius };
    this.root.add(inst);
    if (fyOverHeight) this.lookFromSensor(c, fyOverHeight);
    else this.frameBox(box.getCenter(new THREE.Vector3()), radius);
    this.controls.update();
    this.requestRender();
  }

  /** No observed points: the observation cannot be computed (an intrinsics field is missing
   * or bad), and the previous one's points must not go on standing for it. */
  clearObserved() {
    if (this.observed) this.root.remove(this.observed); // removed only: see setObserved
    this.observed = null;
    this.observedInfo = null;
    this.requestRender();
  }

  private observedInfo: { points: Float32Array; pointSize: number; radius: number } | null = null;

  /** For tests: the share of the drawn observed points inside the view frustum, their cube
   * edge and the radius of their bounding box. */
  observedStats(): { inView: number; pointSize: number; radius: number } | null {
    const o = this.observedInfo;
    if (!o) return null;
    this.root.updateMatrixWorld();
    this.camera.updateMatrixWorld();
    const p = new THREE.Vector3();
    const n = o.points.length / 3;
    let inside = 0;
    for (let i = 0; i < n; i++) {
      p.set(o.points[3 * i], o.points[3 * i + 1], o.points[3 * i + 2]).applyMatrix4(this.root.matrixWorld).project(this.camera);
      if (Math.abs(p.x) <= 1 && Math.abs(p.y) <= 1 && Math.abs(p.z) <= 1) inside++;
    }
    return { inView: n ? inside / n : 0, pointSize: o.pointSize, radius: o.radius };
  }

  /** The gizmo's mode ("translate" or "rotate"). */
  get gizmoMode(): string {
    return this.gizmo.mode;
  }

  /** From the sensor (the origin) at the observation's centroid `c` (camera frame). */
  private lookFromSensor(c: THREE.Vector3, fyOverHeight: number) {
    this.camera.fov = (2 * Math.atan(0.5 / fyOverHeight) * 180) / Math.PI;
    this.camera.near = Math.max(c.length() / 100, 0.001);
    this.camera.far = c.length() * 10 + 1;
    this.camera.updateProjectionMatrix();
    this.camera.position.set(0, 0, 0);
    const target = new THREE.Vector3(c.x, -c.y, -c.z); // the root's 180° turn about X
    this.controls.target.copy(target);
    this.camera.lookAt(target);
  }

  /** The whole sphere of `radius` about `center` (camera frame) in view, seen along the
   * capture's +Z (as a sensor at −Z would see it). */
  private frameBox(center: THREE.Vector3, radius: number) {
    this.camera.fov = 45;
    const dist = (1.15 * radius) / Math.sin((this.camera.fov * Math.PI) / 360);
    this.camera.near = Math.max(dist / 1000, (dist - 2 * radius) / 2, 1e-6);
    this.camera.far = dist + 4 * radius;
    this.camera.updateProjectionMatrix();
    const target = new THREE.Vector3(center.x, -center.y, -center.z); // the root's turn
    this.camera.position.set(target.x, target.y, target.z + dist);
    this.controls.target.copy(target);
    this.camera.lookAt(target);
  }

  /**
   * The cube edge for the drawn points: 1.2 × the median distance from up to 256 of them to
   * their nearest neighbour (so a surface looks closed whatever its unit and density),
   * between radius / 2000 and radius / 25.
   */
  private static pointSize(points: Float32Array, radius: number): number {
    const n = points.length / 3;
    if (n < 2) return radius / 50;
    const probes = Math.min(256, n);
    const nearest: number[] = [];
    for (let k = 0; k < probes; k++) {
      const i = Math.floor((k * n) / probes);
      const [x, y, z] = [points[3 * i], points[3 * i + 1], points[3 * i + 2]];
      let best = Infinity;
      for (let j = 0; j < n; j++) {
        const d = (points[3 * j] - x) ** 2 + (points[3 * j + 1] - y) ** 2 + (points[3 * j + 2] - z) ** 2;
        if (d > 0 && d < best) best = d; // 0: the point itself, or a duplicate
      }
      if (best < Infinity) nearest.push(Math.sqrt(best));
    }
    nearest.sort((a, b) => a - b);
    const median = nearest.length ? nearest[nearest.length >> 1] : radius / 50;
    return Math.min(Math.max(1.2 * median, radius / 2000), radius / 25);
  }

  /** The model, shown at `before` (wireframe) and at `after` (solid) poses. */
  setModel(mesh: MeshData) {
    for (const o of [this.before, this.after]) if (o) this.root.remove(o); // see setObserved
    this.gizmo.detach();
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.BufferAttribute(mesh.vertices, 3));
    geo.setIndex(new THREE.BufferAttribute(mesh.triangles, 1));
    geo.computeVertexNormals();
    this.before = new THREE.Mesh(geo, new THREE.MeshBasicMaterial({ color: 0x8892a0, wireframe: true, transparent: true, opacity: 0.35 }));
    this.after = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color: 0xffa640, roughness: 0.6, transparent: true, opacity: 0.85 }));
    for (const o of [this.before, this.after]) {
      o.matrixAutoUpdate = true;
      o.visible = false;
      this.root.add(o);
    }
    this.requestRender();
  }

  private static place(o: THREE.Object3D, cameraFromModel: Float32Array) {
    const m = new THREE.Matrix4().fromArray(cameraFromModel);
    m.decompose(o.position, o.quaternion, o.scale);
    o.visible = true;
  }

  setBefore(cameraFromModel: Float32Array | null) {
    if (!this.before) return;
    if (cameraFromModel) View.place(this.before, cameraFromModel);
    else this.before.visible = false;
    this.requestRender();
  }

  setAfter(cameraFromModel: Float32Array | null) {
    if (!this.after) return;
    if (cameraFromModel) View.place(this.after, cameraFromModel);
    else this.after.visible = false;
    this.requestRender();
  }

  /**
   * The network's kept matches as lines from the model point at `cameraFromModel` to its
   * observed point (`segments`: 6 floats per match, model-frame source then camera-frame
   * target, as the package's `result.matches`); null hides them.
   */
  setMatches(segments: Float32Array | null, cameraFromModel: Float32Array | null) {
    if (this.matches) this.root.remove(this.matches); // see setObserved
    this.matches = null;
    if (segments && cameraFromModel && segments.length >= 6) {
      const T = cameraFromModel;
      const pos = new Float32Array(segments.length);
      for (let k = 0; k + 5 < segments.length; k += 6) {
        const [x, y, z] = [segments[k], segments[k + 1], segments[k + 2]];
        for (let i = 0; i < 3; i++) pos[k + i] = T[i] * x + T[4 + i] * y + T[8 + i] * z + T[12 + i];
        pos.set(segments.subarray(k + 3, k + 6), k + 3);
      }
      const geo = new THREE.BufferGeometry();
      geo.setAttribute("position", new THREE.BufferAttribute(pos, 3));
      this.matches = new THREE.LineSegments(geo, View.matchMaterial);
      this.root.add(this.matches);
    }
    this.requestRender();
  }

  /** Shows the gizmo on the registered model; `onChange` gets the new camera_from_model. */
  setGizmo(on: boolean, onChange: (cameraFromModel: Float32Array) => void) {
    this.onGizmo = onChange;
    if (on && this.after) {
      this.after.visible = true;
      this.gizmo.attach(this.after);
    } else this.gizmo.detach();
    this.requestRender();
  }
}
