// The realreg demo: load a CAD mesh and a depth capture (or the bundled LM-O frame), register
// them in a Worker (realreg/worker) with the chosen method and backend, and show the result
// in 3D (three.js WebGPU) and over the image, with the errors against a ground truth when one
// is given. The page consumes the npm package exactly as an outside app would; user files are
// read locally and never sent anywhere.
import { init, loadMesh, loadCloud, readDepthPng, readMaskPng, depthToPoints, visibleMask, poseFromBop, poseToBop, sampleSurface } from "realreg";
import { RegistrarWorker } from "realreg/worker";
import { View } from "./view";
import { addError, centroidPose, rotationErrorDeg, diameterOf, scaleMesh, transformPoint } from "./pose";

type Mesh = { kind: "mesh"; vertices: Float32Array; triangles: Uint32Array };
type Depth = { width: number; height: number; data: Uint16Array };
type Camera = { K: number[]; depthScale: number };
type Gt = { cameraFromModel: Float32Array; objId?: number };

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const SAMPLE = "/sample";
const SAMPLE_OBJECTS = [1, 5, 6, 8, 9, 10, 11, 12];

const state: {
  mesh: Mesh | null;
  meshUnitScale: number;
  depth: Depth | null;
  camera: Camera | null;
  mask: Uint8Array | null;
  cloud: Float32Array | null;
  rgb: ImageBitmap | null;
  gt: Gt | null;
  gtFile: Record<string, Array<{ obj_id: number; cam_R_m2c: number[]; cam_t_m2c: number[] }>> | null;
  diameter: number | null;
  symmetric: boolean;
  objId: number | null;
  pose: Float32Array | null;
  /** BPNet's kept matches of the last result (the package's `result.matches`). */
  matches: Float32Array | null;
  running: AbortController | null;
  worker: RegistrarWorker | null;
  workerBackend: string;
  view: View | null;
} = {
  mesh: null, meshUnitScale: 1, depth: null, camera: null, mask: null, cloud: null, rgb: null, gt: null,
  gtFile: null, diameter: null, symmetric: false, objId: null, pose: null, matches: null, running: null, worker: null,
  workerBackend: "", view: null,
};

function setStatus(s: string) {
  $("status").textContent = s;
}

function fieldError(input: string, message: string) {
  const p = document.querySelector(`.error[data-for="${input}"]`);
  if (p) p.textContent = message;
}

function clearErrors() {
  document.querySelectorAll(".error").forEach((e) => (e.textContent = ""));
}

function describe(e: unknown): string {
  const err = e as { code?: string; message?: string };
  return err?.code ? `${err.code}: ${err.message}` : String(err?.message ?? e);
}

async function fetchBytes(url: string): Promise<Uint8Array> {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
  return new Uint8Array(await r.arrayBuffer());
}

async function fileBytes(input: HTMLInputElement): Promise<Uint8Array | null> {
  const f = input.files?.[0];
  return f ? new Uint8Array(await f.arrayBuffer()) : null;
}

const ext = (name: string) => name.toLowerCase().split(".").pop() ?? "";

/** The camera of image `imId` from a BOP `scene_camera.json`, or a dataset `camera.json`. */
function parseCamera(text: string, imId: number): Camera {
  const j = JSON.parse(text);
  const entry = j[String(imId)] ?? (j.cam_K || j.fx ? j : null);
  if (!entry) {
    const ids = Object.keys(j).slice(0, 5).join(", ");
    throw new Error(`no camera for image ${imId} (the file has images ${ids}…); set "image" to one of them`);
  }
  const K = entry.cam_K ?? [entry.fx, 0, entry.cx, 0, entry.fy, entry.cy, 0, 0, 1];
  if (!Array.isArray(K) || K.length !== 9 || K.some((v: unknown) => typeof v !== "number" || !Number.isFinite(v)))
    throw new Error("cam_K must be 9 finite numbers (row-major)");
  return { K, depthScale: Number(entry.depth_scale ?? 1) };
}

function cameraFromForm(): Camera | null {
  const v = (id: string) => Number(($(id) as HTMLInputElement).value);
  const [fx, fy, cx, cy, s] = [v("fx"), v("fy"), v("cx"), v("cy"), v("depth-scale")];
  if (![fx, fy, cx, cy, s].every((x) => Number.isFinite(x)) || fx <= 0 || fy <= 0 || s <= 0) return null;
  return { K: [fx, 0, cx, 0, fy, cy, 0, 0, 1], depthScale: s };
}

function fillForm(c: Camera) {
  const set = (id: string, x: number) => (($(id) as HTMLInputElement).value = String(x));
  set("fx", c.K[0]);
  set("fy", c.K[4]);
  set("cx", c.K[2]);
  set("cy", c.K[5]);
  set("depth-scale", c.depthScale);
}

/** The observed points: the cloud file, or the depth back-projected inside the mask. */
function scenePoints(): Float32Array {
  if (state.cloud) return state.cloud;
  if (!state.depth) throw new Error("load a depth PNG (with its camera) or a point cloud first");
  const cam = cameraFromForm() ?? state.camera;
  if (!cam) throw new Error("the camera intrinsics are missing: load scene_camera.json or fill fx, fy, cx, cy");
  if (state.mask && state.mask.length !== state.depth.width * state.depth.height)
    throw new Error(`the mask is not the depth image's size (${state.depth.width}×${state.depth.height})`);
  return depthToPoints(state.depth, { K: cam.K, depthScale: cam.depthScale, mask: state.mask ?? undefined });
}

function modelMesh(): Mesh {
  if (!state.mesh) throw new Error("load a model mesh first");
  return state.meshUnitScale === 1 ? state.mesh : (scaleMesh(state.mesh, state.meshUnitScale) as Mesh);
}

/** A copy for the worker, which takes ownership of (transfers) the arrays it is given. */
function copyMesh(m: Mesh): Mesh {
  return { kind: "mesh", vertices: m.vertices.slice(), triangles: m.triangles.slice() };
}

function showObservation() {
  const view = state.view;
  if (!view) return;
  let pts: Float32Array;
  try {
    pts = scenePoints();
  } catch {
    return;
  }
  const cam = cameraFromForm() ?? state.camera;
  const fyOverH = cam && state.depth ? cam.K[4] / state.depth.height : undefined;
  const d = state.diameter ?? 100;
  view.setObserved(pts, d / 80, fyOverH);
}

async function ensureWorker(): Promise<RegistrarWorker> {
  const backend = ($("backend") as HTMLSelectElement).value as "cpu" | "webgpu";
  if (state.worker && state.workerBackend === backend) return state.worker;
  if (state.worker) await state.worker.free().catch(() => {});
  state.worker = null;
  setStatus(`starting the ${backend} registrar`);
  state.worker = await RegistrarWorker.create({ backend, fallback: "cpu" });
  state.workerBackend = backend;
  const got = (state.worker as unknown as { backend?: string }).backend;
  if (got && got !== backend) $("backend-note").textContent = `WebGPU did not start; running on ${got}.`;
  return state.worker;
}

function methodOptions(value: string): { method: string; refine: "icp" | "icp-flips" | "none" } {
  const [method, refine] = value.split("+");
  return { method, refine: refine === "icp" || refine === "icp-flips" ? refine : "none" };
}

/** The match lines, at the shown pose, when the toggle is on. */
function showMatches() {
  const on = ($("show-matches") as HTMLInputElement).checked;
  state.view?.setMatches(on ? state.matches : null, state.pose);
}

function showResult(r: { cameraFromModel: Float32Array; rotation: number[]; translation: number[]; fitness: number; inliers: number; confidence?: number; lowConfidence?: boolean; timingsMs: Record<string, number>; matches?: Float32Array }) {
  state.pose = r.cameraFromModel;
  state.matches = r.matches ?? null;
  state.view?.setAfter(r.cameraFromModel);
  showMatches();
  $("fitness").textContent = `${r.fitness.toFixed(3)} / ${r.inliers}`;
  $("confidence").textContent = r.confidence === undefined ? "" :
    `${r.confidence.toFixed(2)}${r.lowConfidence ? " — low: check this pose" : ""}`;
  $("timings").textContent = Object.entries(r.timingsMs).map(([k, v]) => `${k} ${v.toFixed(0)}`).join(", ");
  showPose(r.cameraFromModel);
}

function showPose(m: Float32Array) {
  const { rotation: R, translation: t } = poseToBop(m);
  $("bop-r").textContent = R.map((x: number) => x.toFixed(5)).join(" ");
  $("bop-t").textContent = t.map((x: number) => x.toFixed(3)).join(" ");
  $("pose").textContent = Array.from(m).map((x) => String(Number(x.toPrecision(7)))).join(" ");
  if (state.gt && state.mesh) {
    const mesh = modelMesh();
    const rot = rotationErrorDeg(m, state.gt.cameraFromModel);
    const tr = Math.hypot(m[12] - state.gt.cameraFromModel[12], m[13] - state.gt.cameraFromModel[13], m[14] - state.gt.cameraFromModel[14]);
    const d = state.diameter ?? diameterOf(mesh.vertices);
    const a = addError(mesh.vertices, m, state.gt.cameraFromModel, state.symmetric);
    $("rot-err").textContent = rot.toFixed(2);
    $("trans-err").textContent = tr.toFixed(2);
    $("add-ok").textContent = String(a < 0.1 * d);
    $("add").textContent = `(${state.symmetric ? "ADD-S" : "ADD"} ${a.toFixed(1)}, 0.1 d = ${(0.1 * d).toFixed(1)})`;
  } else {
    for (const id of ["rot-err", "trans-err", "add-ok", "add"]) $(id).textContent = "";
  }
  drawOverlay();
}

/** The posed model's surface samples projected onto the RGB (or the depth) image. */
function drawOverlay() {
  const canvas = $("overlay") as HTMLCanvasElement;
  const cam = cameraFromForm() ?? state.camera;
  const w = state.rgb?.width ?? state.depth?.width ?? 0;
  const h = state.rgb?.height ?? state.depth?.height ?? 0;
  if (!w || !h) return;
  canvas.width = w;
  canvas.height = h;
  const g = canvas.getContext("2d")!;
  if (state.rgb) g.drawImage(state.rgb, 0, 0);
  else if (state.depth) {
    const img = g.createImageData(w, h);
    let max = 1;
    for (const v of state.depth.data) max = Math.max(max, v);
    state.depth.data.forEach((v, i) => {
      const c = v ? 255 - Math.round((200 * v) / max) : 0;
      img.data.set([c, c, c, 255], 4 * i);
    });
    g.putImageData(img, 0, 0);
  }
  if (!cam || !state.pose || !state.mesh) return;
  const samples = sampleSurface(modelMesh(), 6000, 0).points as Float32Array;
  g.fillStyle = "rgba(255, 150, 40, 0.55)";
  const [fx, , cx, , fy, cy] = cam.K;
  for (let i = 0; i < samples.length; i += 3) {
    const [x, y, z] = transformPoint(state.pose, samples[i], samples[i + 1], samples[i + 2]);
    if (z <= 0) continue;
    g.fillRect(fx * (x / z) + cx - 1, fy * (y / z) + cy - 1, 2, 2);
  }
}

/** Runs one job at a time (a second is refused with a message), with the cancel button
 * wired to its signal; errors and cancellation end in the status line. */
async function job(body: (signal: AbortSignal) => Promise<void>) {
  if (state.running) {
    $("error-message").textContent = "a job is running: wait for it or cancel it first";
    return;
  }
  clearErrors();
  const controller = new AbortController();
  state.running = controller;
  ($("cancel") as HTMLButtonElement).disabled = false;
  try {
    await body(controller.signal);
  } catch (e) {
    const err = e as { name?: string; code?: string };
    if (err?.name === "AbortError" || err?.code === "ABORTED") setStatus("cancelled");
    else {
      $("error-message").textContent = describe(e);
      setStatus("error");
    }
  } finally {
    state.running = null;
    ($("cancel") as HTMLButtonElement).disabled = true;
  }
}

/** The registration itself, inside a `job`. */
async function register(kind: "run" | "refine", signal: AbortSignal) {
  const progress = $("progress") as HTMLProgressElement;
  progress.value = 0;
  const mesh = modelMesh();
  const scene = scenePoints();
  const w = await ensureWorker();
  const value = kind === "refine" ? "icp" : ($("method") as HTMLSelectElement).value;
  setStatus(`running ${value}`);
  const onProgress = (e: { stage: string; step: number; steps: number }) => {
    progress.value = e.step / Math.max(e.steps, 1);
    // The last event's stage is "done" while the result is still to be shown: the status
    // says "done" only once the job has ended.
    setStatus(`running ${value}: ${e.stage === "done" ? "finishing" : e.stage}`);
  };
  const t0 = performance.now();
  let r;
  if (value === "icp") {
    const init = state.pose ?? null;
    if (!init) throw new Error("ICP refines the shown pose: run a global method or move the model with the gizmo first");
    state.view?.setBefore(init);
    r = await w.refinePose(copyMesh(mesh), scene.slice(), { initCameraFromModel: init, signal, onProgress });
  } else {
    const o = methodOptions(value);
    state.view?.setBefore(null);
    r = await w.register(copyMesh(mesh), scene.slice(), { method: o.method as "bpnet", refine: o.refine, signal, onProgress });
  }
  progress.value = 1;
  showResult(r as never);
  (window as unknown as { __lastRunMs: number }).__lastRunMs = performance.now() - t0;
  setStatus(`${value}: done`);
}

const runRegistration = (kind: "run" | "refine") => job((signal) => register(kind, signal));

async function loadSample(obj: number) {
  clearErrors();
  setStatus(`loading the LM-O sample, object ${obj}`);
  const s = `${SAMPLE}/test/000002`;
  const [meshBytes, depthBytes, camText, gtText, infoText] = await Promise.all([
    fetchBytes(`${SAMPLE}/models/obj_${String(obj).padStart(6, "0")}.ply`),
    fetchBytes(`${s}/depth/000003.png`),
    fetch(`${s}/scene_camera.json`).then((r) => r.text()),
    fetch(`${s}/scene_gt.json`).then((r) => r.text()),
    fetch(`${SAMPLE}/models/models_info.json`).then((r) => r.text()),
  ]);
  state.mesh = loadMesh(meshBytes, "ply") as Mesh;
  state.meshUnitScale = 1;
  ($("model-unit") as HTMLSelectElement).value = "mm";
  state.depth = readDepthPng(depthBytes) as Depth;
  state.camera = parseCamera(camText, 3);
  fillForm(state.camera);
  ($("im-id") as HTMLInputElement).value = "3";
  state.gtFile = JSON.parse(gtText);
  const info = JSON.parse(infoText)[String(obj)];
  state.diameter = info?.diameter ?? null;
  state.symmetric = Boolean(info?.symmetries_discrete || info?.symmetries_continuous);
  state.objId = obj;
  state.cloud = null;
  pickGt();
  // The sample has no mask_visib/: the object's visible mask as the BOP toolkit computes it
  // from the ground truth (a labelling tool would use a segmentation instead).
  state.mask = state.gt
    ? (visibleMask(state.mesh, state.depth, { K: state.camera.K, depthScale: state.camera.depthScale, cameraFromModel: state.gt.cameraFromModel, delta: 15 }) as Uint8Array)
    : null;
  try {
    const rgb = await fetchBytes(`${s}/rgb/000003.png`);
    state.rgb = await createImageBitmap(new Blob([rgb], { type: "image/png" }));
  } catch {
    state.rgb = null;
  }
  state.pose = null;
  state.matches = null;
  showMatches();
  state.view?.setModel(state.mesh);
  state.view?.setAfter(null);
  state.view?.setBefore(null);
  showObservation();
  drawOverlay();
  setStatus("sample loaded");
}

function pickGt() {
  const imId = Number(($("im-id") as HTMLInputElement).value);
  const list = state.gtFile?.[String(imId)];
  const entry = list?.find((o) => state.objId == null || o.obj_id === state.objId) ?? list?.[0];
  state.gt = entry ? { cameraFromModel: poseFromBop(entry.cam_R_m2c, entry.cam_t_m2c), objId: entry.obj_id } : null;
}

function download(name: string, text: string) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type: "application/json" }));
  a.download = name;
  a.click();
  URL.revokeObjectURL(a.href);
}

function bindFiles() {
  const on = (id: string, f: (bytes: Uint8Array, name: string) => Promise<void> | void) => {
    const input = $(id) as HTMLInputElement;
    input.addEventListener("change", async () => {
      fieldError(id, "");
      const bytes = await fileBytes(input);
      if (!bytes) return;
      try {
        await f(bytes, input.files![0].name);
        setStatus(`${input.files![0].name} loaded`);
      } catch (e) {
        fieldError(id, `${input.files![0].name}: ${describe(e)}`);
        setStatus("error");
      }
    });
  };
  on("model-file", (b, name) => {
    const format = ext(name);
    if (!["off", "ply", "obj", "stl"].includes(format)) throw new Error(`unknown mesh format .${format} (OFF, PLY, OBJ, STL)`);
    state.mesh = loadMesh(b, format as "ply") as Mesh;
    state.diameter = null;
    state.symmetric = false;
    state.objId = null;
    state.pose = null;
    state.view?.setModel(modelMesh());
    state.view?.setAfter(null);
  });
  on("depth-file", (b) => {
    state.depth = readDepthPng(b) as Depth;
    state.cloud = null;
    state.mask = null;
    state.rgb = null;
    showObservation();
    drawOverlay();
  });
  on("camera-file", (b) => {
    state.camera = parseCamera(new TextDecoder().decode(b), Number(($("im-id") as HTMLInputElement).value));
    fillForm(state.camera);
    showObservation();
  });
  on("mask-file", (b) => {
    const m = readMaskPng(b) as { width: number; height: number; data: Uint8Array };
    if (state.depth && (m.width !== state.depth.width || m.height !== state.depth.height))
      throw new Error(`the mask is ${m.width}×${m.height}, the depth image ${state.depth.width}×${state.depth.height}`);
    state.mask = m.data;
    showObservation();
  });
  on("cloud-file", (b, name) => {
    const format = ext(name);
    if (!["ply", "pcd"].includes(format)) throw new Error(`unknown cloud format .${format} (PLY, PCD)`);
    state.cloud = loadCloud(b, format as "ply") as Float32Array;
    showObservation();
  });
  on("rgb-file", async (b, name) => {
    state.rgb = await createImageBitmap(new Blob([b], { type: ext(name) === "png" ? "image/png" : "image/jpeg" }));
    drawOverlay();
  });
  on("gt-file", (b) => {
    state.gtFile = JSON.parse(new TextDecoder().decode(b));
    pickGt();
    if (!state.gt) throw new Error(`no ground truth for image ${($("im-id") as HTMLInputElement).value}`);
    if (state.pose) showPose(state.pose);
  });
  ($("model-unit") as HTMLSelectElement).addEventListener("change", (e) => {
    state.meshUnitScale = (e.target as HTMLSelectElement).value === "m" ? 1000 : 1;
    if (state.mesh) state.view?.setModel(modelMesh());
  });
}

/** Fine-tunes on the loaded mesh with a live loss chart, then registers again. */
const fineTune = () => job(async (signal) => {
  const chart = $("loss-chart") as HTMLCanvasElement;
  const g = chart.getContext("2d")!;
  const losses: number[] = [];
  const iters = Math.max(1, Math.min(500, Number(($("ft-iters") as HTMLInputElement).value) || 20));
  const w = await ensureWorker();
  setStatus(`fine-tuning: 0 / ${iters}`);
  await w.trainer({
    mesh: copyMesh(modelMesh()),
    iters,
    batch: 2,
    signal,
    onProgress: (e: { iteration: number; iters: number; loss: number }) => {
      losses.push(e.loss);
      setStatus(`fine-tuning: ${e.iteration} / ${e.iters}, loss ${e.loss.toFixed(3)}`);
      g.clearRect(0, 0, chart.width, chart.height);
      const hi = Math.max(...losses), lo = Math.min(...losses);
      g.strokeStyle = "#d2691e";
      g.beginPath();
      losses.forEach((l, i) => {
        const x = (i / Math.max(iters - 1, 1)) * (chart.width - 4) + 2;
        const y = chart.height - 4 - ((l - lo) / Math.max(hi - lo, 1e-6)) * (chart.height - 8);
        if (i) g.lineTo(x, y);
        else g.moveTo(x, y);
      });
      g.stroke();
    },
  } as never);
  await register("run", signal);
});

async function main() {
  const sel = $("object") as HTMLSelectElement;
  for (const o of SAMPLE_OBJECTS) sel.add(new Option(`object ${o}`, String(o), o === 5, o === 5));
  $("credit").textContent =
    "Sample: LM-O (Linemod-Occluded; Brachmann et al. 2014, in the BOP benchmark), test scene 2 image 3 — depth from the SAM-6D example, " +
    "ground truth, camera and models from yufu-wang/6D_Pose; the dataset's terms are BOP's (bop.felk.cvut.cz). Served from ../shared/data (see its MANIFEST.md). " +
    "No mask_visib ships with it: the object mask is computed from the ground truth, as the BOP toolkit does.";
  if (!("gpu" in navigator)) {
    const opt = ($("backend") as HTMLSelectElement).querySelector('option[value="webgpu"]') as HTMLOptionElement;
    opt.disabled = true;
    $("backend-note").textContent = "WebGPU compute is unavailable here (navigator.gpu is missing: another browser, or a page not served from localhost/https); registration runs on the CPU.";
  }
  await init();
  state.view = await View.create($("three"));
  $("renderer-note").textContent = !state.view.isWebGPU
    ? `renderer: WebGL2 (${View.fallbackReason ?? "WebGPU is unavailable"})`
    : View.presentation === "readback"
      ? `renderer: WebGPU, drawing offscreen; each frame is copied to the page (this browser's WebGPU canvas cannot present: ${View.fallbackReason})`
      : "renderer: WebGPU";
  (window as unknown as { __renderer: string }).__renderer = state.view.isWebGPU ? "webgpu" : "webgl2";
  (window as unknown as { __presentation: string }).__presentation = View.presentation;
  (window as unknown as { __litPixels: () => Promise<number> }).__litPixels = async () => (await state.view?.litPixels()) ?? 0;
  bindFiles();
  $("load-sample").addEventListener("click", () => loadSample(Number(sel.value)).catch((e) => { console.error(e?.stack ?? e); $("error-message").textContent = describe(e); setStatus("error"); }));
  sel.addEventListener("change", () => $("load-sample").click());
  $("run-button").addEventListener("click", () => void runRegistration("run"));
  $("refine").addEventListener("click", () => void runRegistration("refine"));
  $("cancel").addEventListener("click", () => state.running?.abort());
  $("finetune").addEventListener("click", () => void fineTune());
  $("show-matches").addEventListener("change", showMatches);
  (window as unknown as { __matchLines: () => number }).__matchLines = () => (state.matches && ($("show-matches") as HTMLInputElement).checked ? state.matches.length / 6 : 0);
  ($("gizmo") as HTMLInputElement).addEventListener("change", (e) => {
    const on = (e.target as HTMLInputElement).checked;
    if (on && !state.pose && state.mesh) {
      // Nothing registered yet: start a labelling session from the model's centroid on the
      // observation's centroid (identity rotation), then drag it to a rough pose.
      try {
        state.pose = centroidPose(modelMesh().vertices, scenePoints());
        state.view?.setAfter(state.pose);
      } catch (err) {
        $("error-message").textContent = describe(err);
      }
    }
    state.view?.setGizmo(on, (m) => {
      state.pose = m;
      showPose(m);
      showMatches();
    });
  });
  $("export-json").addEventListener("click", () => {
    if (!state.pose) return;
    const { rotation: R, translation: t } = poseToBop(state.pose);
    download("pose.json", JSON.stringify({ cam_R_m2c: R, cam_t_m2c: t, cameraFromModel: Array.from(state.pose) }, null, 1));
  });
  $("export-bop").addEventListener("click", () => {
    if (!state.pose) return;
    const { rotation: R, translation: t } = poseToBop(state.pose);
    const im = ($("im-id") as HTMLInputElement).value;
    download("scene_gt.json", JSON.stringify({ [im]: [{ cam_R_m2c: R, cam_t_m2c: t, obj_id: state.objId ?? 1 }] }, null, 1));
  });
  await loadSample(5);
  ensureWorker().then(() => setStatus("ready")).catch((e) => { $("error-message").textContent = describe(e); setStatus("error"); });
}

main().catch((e) => {
  $("error-message").textContent = describe(e);
  setStatus("error");
});
