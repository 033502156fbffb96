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
type ModelInfo = { diameter?: number; symmetries_discrete?: unknown[]; symmetries_continuous?: unknown[] };

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const SAMPLE = "/sample";
const SAMPLE_OBJECTS = [1, 5, 6, 8, 9, 10, 11, 12];

const state: {
  /** Bumped whenever the model or the observation changes (`inputsChanged`): a job keeps the
   * value of its start and drops a result that arrives for inputs that are gone. */
  inputs: number;
  mesh: Mesh | null;
  meshUnitScale: number;
  depth: Depth | null;
  /** The camera file's text, so a change of "image" can pick that image's camera (the
   * intrinsics form, which the file fills, is the camera a run uses). */
  cameraText: string | null;
  /** The camera file's text is the sample's scene_camera.json (not a file of the user's). */
  cameraIsSample: boolean;
  /** The intrinsics fields that still hold the bundled sample's values: filled by a sample
   * load (or by "image" from the sample's camera file), neither by a camera file of the
   * user's nor typed since. With a depth PNG of the user's they are another camera's: the
   * page says so, or clears them (`sampleIntrinsicsForDepth`, `intrinsicsNote`). */
  sampleFields: Set<string>;
  /** The image size of the sample's camera (its depth image); null before a sample loaded. */
  sampleSize: { width: number; height: number } | null;
  /** The depth image is the sample's (false: a depth PNG of the user's). */
  depthIsSample: boolean;
  /** The sample object loaded last (null: none has loaded): the selector goes back to it
   * when a pick fails or is cancelled. */
  sampleObj: number | null;
  mask: Uint8Array | null;
  /** The object whose ground truth the mask was computed from (the sample: it has no
   * mask_visib/); null for a mask file or no mask. Another model makes such a mask wrong. */
  maskOf: number | null;
  cloud: Float32Array | null;
  rgb: ImageBitmap | null;
  gt: Gt | null;
  gtFile: Record<string, Array<{ obj_id: number; cam_R_m2c: number[]; cam_t_m2c: number[] }>> | null;
  /** The ground-truth file is the user's own scene_gt.json (not the sample's): a new depth
   * PNG keeps it (the user's capture and its labels), while the sample's goes. */
  gtUploaded: boolean;
  /** The sample's models_info.json (diameter, symmetries by object id): the ground truth of
   * an object is scored with its diameter and, for a symmetric one, with ADD-S. */
  modelsInfo: Record<string, ModelInfo> | null;
  /** The image id the page uses ("image", once accepted: a refused change is reverted). */
  imId: number;
  /** The scoring of the picked ground truth: from models_info.json for its object (`pickGt`). */
  diameter: number | null;
  symmetric: boolean;
  objId: number | null;
  pose: Float32Array | null;
  /** BPNet's kept matches of the last result (the package's `result.matches`). */
  matches: Float32Array | null;
  running: AbortController | null;
  /** Settles when the running job has ended (its `finally` ran). */
  ended: Promise<void>;
  worker: RegistrarWorker | null;
  /** The worker's weights were fine-tuned (a new worker starts with the bundled ones). */
  tuned: boolean;
  /** What the backend note said when this worker started (a fallback's reason). */
  workerNotes: string[];
  workerBackend: string;
  view: View | null;
} = {
  inputs: 0, mesh: null, meshUnitScale: 1, depth: null, cameraText: null, cameraIsSample: false, sampleFields: new Set(),
  sampleSize: null, depthIsSample: false, sampleObj: null, mask: null, maskOf: null,
  cloud: null, rgb: null, gt: null, gtFile: null, gtUploaded: false, modelsInfo: null, imId: 3, diameter: null, symmetric: false, objId: null, pose: null,
  matches: null, running: null, ended: Promise.resolve(), worker: null, tuned: false, workerNotes: [], workerBackend: "", view: null,
};

/** The result table's cells that belong to one result (the ground-truth row does not). */
const RESULT_FIELDS = ["rot-err", "trans-err", "add-ok", "add", "confidence", "fitness", "timings", "bop-r", "bop-t", "pose"];
/** The intrinsics fields (ids), and how a message names each. */
const INTRINSICS = ["fx", "fy", "cx", "cy", "depth-scale"];
const FIELD_NAMES: Record<string, string> = { fx: "fx", fy: "fy", cx: "cx", cy: "cy", "depth-scale": "the depth scale" };
const FILE_INPUTS = ["model-file", "depth-file", "camera-file", "mask-file", "cloud-file", "rgb-file", "gt-file"];
const BUSY = "a job is running: wait for it or cancel it first";
const NO_GPU_NOTE = "WebGPU compute is unavailable here (navigator.gpu is missing: another browser, or a page not served from localhost/https); registration runs on the CPU.";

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

/** An error for the page: the package's string code and message; a DOMException's name and
 * message (its numeric legacy `code`, "11", says nothing to a reader). */
function describe(e: unknown): string {
  const err = e as { code?: unknown; name?: string; message?: string };
  if (typeof err?.code === "string" && err.code) return `${err.code}: ${err.message}`;
  if (e instanceof DOMException) return `${err.name}: ${err.message}`;
  return String(err?.message ?? e);
}

/** An error about a file: the package names parsed bytes "<bytes>" (its parsers are given no
 * name), so the page puts the file's name there, or in front. */
function describeFile(e: unknown, name: string): string {
  const d = describe(e);
  return d.includes("<bytes>") ? d.replace("<bytes>", name) : `${name}: ${d}`;
}

function note(id: string, text: string) {
  const p = document.querySelector(`.note[data-for="${id}"]`);
  if (p) p.textContent = text;
}

/** Empties file inputs (and their notes and errors) whose file is no longer what the page
 * uses: a sample or another observation replaced it. */
function resetFileInputs(...ids: string[]) {
  for (const id of ids) {
    ($(id) as HTMLInputElement).value = "";
    note(id, "");
    fieldError(id, "");
  }
}

const abortError = () => new DOMException("the job was cancelled", "AbortError");

async function fetchBytes(url: string, signal?: AbortSignal): Promise<Uint8Array> {
  const r = await fetch(url, { signal });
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

/** The image id of the depth image (the key in scene_camera.json / scene_gt.json). */
function imageId(): number {
  return state.imId;
}

/** Sets "image" (the field and the id the page uses). */
function setImageId(id: number) {
  state.imId = id;
  ($("im-id") as HTMLInputElement).value = String(id);
}

/** The intrinsics form as a camera. The form is what the run uses (a camera file fills it), so
 * a bad field is an error naming it, never silently replaced by the file's value. */
function cameraFromForm(): Camera {
  const raw = (id: string) => ($(id) as HTMLInputElement).value.trim();
  // Several empty fields (a depth PNG of another size than the sample's clears them): all of
  // them are named at once; a single one below, with what it is.
  const empty = INTRINSICS.filter((id) => raw(id) === "");
  if (empty.length > 1)
    throw new Error(`the camera intrinsics are missing: enter ${fieldList(empty)}, or load a camera JSON (scene_camera.json)`);
  const read = (id: string, label: string, what: string, positive: boolean) => {
    const r = raw(id);
    if (r === "") throw new Error(`${label} is empty: fill it (${what}) or load scene_camera.json`);
    const x = Number(r);
    if (!Number.isFinite(x) || (positive && x <= 0)) throw new Error(`${label} must be a ${positive ? "positive" : "finite"} number (${what}), not ${r}`);
    return x;
  };
  const fx = read("fx", "fx", "focal length in pixels", true);
  const fy = read("fy", "fy", "focal length in pixels", true);
  const cx = read("cx", "cx", "principal point in pixels", false);
  const cy = read("cy", "cy", "principal point in pixels", false);
  const s = read("depth-scale", "depth scale", "model units per depth unit", true);
  return { K: [fx, 0, cx, 0, fy, cy, 0, 0, 1], depthScale: s };
}

/** The form's camera for drawing (null while a field is bad: nothing is projected then). */
function shownCamera(): Camera | null {
  try {
    return cameraFromForm();
  } catch {
    return null;
  }
}

/** "fx, cy and the depth scale": the fields `ids`, in the form's order. */
function fieldList(ids: Iterable<string>): string {
  const names = INTRINSICS.filter((id) => [...ids].includes(id)).map((id) => FIELD_NAMES[id]);
  return names.length > 1 ? `${names.slice(0, -1).join(", ")} and ${names[names.length - 1]}` : (names[0] ?? "");
}

/** Fills the intrinsics form with `c`, from the bundled sample's camera or from the user's
 * camera file (which fields hold the sample's values is kept: `state.sampleFields`). */
function fillForm(c: Camera, from: "sample" | "file") {
  const set = (id: string, x: number) => (($(id) as HTMLInputElement).value = String(x));
  set("fx", c.K[0]);
  set("fy", c.K[4]);
  set("cx", c.K[2]);
  set("cy", c.K[5]);
  set("depth-scale", c.depthScale);
  state.sampleFields = new Set(from === "sample" ? INTRINSICS : []);
}

/**
 * A depth PNG of the user's came without a camera file, and intrinsics fields still hold the
 * sample's values: those are the camera of the sample's image, not of this one. Of another
 * size than the sample's image they cannot be right: they are cleared, so that a run is
 * refused naming them until they are entered or a camera file is loaded. Of the same size
 * they stay, and the note by the form says they are the sample's (`intrinsicsNote`). Returns
 * a note for the depth input.
 */
function sampleIntrinsicsForDepth(depth: Depth): string {
  // The sample's scene_camera.json holds the cameras of the sample's images, none of this
  // one's: "image" must not fill the form from it (a camera file of the user's stays).
  if (state.cameraIsSample) {
    state.cameraText = null;
    state.cameraIsSample = false;
  }
  const s = state.sampleSize;
  if (!s || !state.sampleFields.size || (depth.width === s.width && depth.height === s.height)) return "";
  const names = fieldList(state.sampleFields);
  for (const id of state.sampleFields) ($(id) as HTMLInputElement).value = "";
  state.sampleFields = new Set();
  return `This image is ${depth.width}×${depth.height}, not the sample camera's ${s.width}×${s.height}: the sample's ${names} were cleared (enter your camera's, or load its camera JSON).`;
}

/** The warning by the intrinsics form: a depth PNG of the user's is back-projected with
 * fields that are still the sample's (its camera, not necessarily the user's). */
function intrinsicsNote(): string {
  if (!state.depth || state.cloud || state.depthIsSample || !state.sampleFields.size) return "";
  const n = state.sampleFields.size;
  const size = state.sampleSize ? `${state.sampleSize.width}×${state.sampleSize.height} ` : "";
  return `Check the intrinsics: ${fieldList(state.sampleFields)} ${n > 1 ? "are" : "is"} still the bundled sample's (its ${size}LM-O camera), not read from your depth PNG. ` +
    `Enter your camera's or load its camera JSON (scene_camera.json); a run uses ${n > 1 ? "them" : "it"} as shown.`;
}

/** The observed points: the cloud file, or the depth back-projected inside the mask. */
function scenePoints(): Float32Array {
  if (state.cloud) return state.cloud;
  if (!state.depth) throw new Error("load a depth PNG (with its camera) or a point cloud first");
  const cam = cameraFromForm();
  if (state.mask && state.mask.length !== state.depth.width * state.depth.height)
    throw new Error(`the mask is not the depth image's size (${state.depth.width}×${state.depth.height})`);
  return depthToPoints(state.depth, { K: cam.K, depthScale: cam.depthScale, mask: state.mask ?? undefined });
}

/** What is derived from the model mesh alone (not from the pose), kept for the mesh and unit
 * scale it was made for: a gizmo move redraws the overlay and the errors, and a large mesh
 * must not be rescaled and resampled on each event. */
const meshCache: { mesh: Mesh | null; scale: number; scaled: Mesh | null; samples: Float32Array | null; diameter: number | null } = {
  mesh: null, scale: 1, scaled: null, samples: null, diameter: null,
};

function meshDerived() {
  if (!state.mesh) throw new Error("load a model mesh first");
  if (meshCache.mesh !== state.mesh || meshCache.scale !== state.meshUnitScale) {
    meshCache.mesh = state.mesh;
    meshCache.scale = state.meshUnitScale;
    meshCache.scaled = state.meshUnitScale === 1 ? state.mesh : (scaleMesh(state.mesh, state.meshUnitScale) as Mesh);
    meshCache.samples = null;
    meshCache.diameter = null;
  }
  return meshCache;
}

/** The model in the page's unit (mm); the same arrays until the mesh or its unit changes
 * (read-only: the worker is given copies, `copyMesh`). */
function modelMesh(): Mesh {
  return meshDerived().scaled!;
}

/** The model's surface samples for the overlay (pose-independent: sampled once per mesh). */
function overlaySamples(): Float32Array {
  const c = meshDerived();
  if (!c.samples) {
    c.samples = sampleSurface(c.scaled!, 6000, 0).points as Float32Array;
    const w = window as unknown as { __overlaySamplings?: number };
    w.__overlaySamplings = (w.__overlaySamplings ?? 0) + 1;
  }
  return c.samples;
}

/** The model's diameter from its vertices (where models_info.json gives none). */
function meshDiameter(): number {
  const c = meshDerived();
  if (c.diameter === null) c.diameter = diameterOf(c.scaled!.vertices);
  return c.diameter;
}

/** A copy for the worker, which takes ownership of (transfers) the arrays it is given. */
function copyMesh(m: Mesh): Mesh {
  return { kind: "mesh", vertices: m.vertices.slice(), triangles: m.triangles.slice() };
}

/** The observed points in the 3D view; a bad intrinsics field is said next to the form. */
function showObservation() {
  fieldError("intrinsics", "");
  note("intrinsics", intrinsicsNote());
  const view = state.view;
  if (!view) return;
  let pts: Float32Array;
  try {
    pts = scenePoints();
  } catch (e) {
    if (state.depth && !state.cloud) fieldError("intrinsics", describe(e));
    // The previous observation's points do not stand for this one.
    view.clearObserved();
    return;
  }
  // A depth capture is seen from its sensor; a cloud is framed on its own extent (the view).
  const cam = state.cloud ? null : shownCamera();
  const fyOverH = cam && state.depth ? cam.K[4] / state.depth.height : undefined;
  view.setObserved(pts, fyOverH);
}

/**
 * Forgets the shown result — pose, matches, result table, progress, the posed model in 3D
 * and over the image — so that nothing of an earlier run stays beside a new run, a failure
 * or new inputs (a "141°" under an error message reads as this run's).
 */
function clearResult() {
  state.pose = null;
  state.matches = null;
  for (const id of RESULT_FIELDS) $(id).textContent = "";
  ($("progress") as HTMLProgressElement).value = 0;
  state.view?.setBefore(null);
  state.view?.setAfter(null);
  showMatches();
  drawOverlay();
}

/** The model or the observation changed: an earlier pose, and a result still to come from a
 * running job, belong to the old inputs. The gizmo goes off (it moved the old pose). */
function inputsChanged() {
  state.inputs++;
  const gizmo = $("gizmo") as HTMLInputElement;
  if (gizmo.checked) {
    gizmo.checked = false;
    state.view?.setGizmo(false, () => {});
  }
  clearResult();
}

async function ensureWorker(): Promise<RegistrarWorker> {
  const backend = ($("backend") as HTMLSelectElement).value as "cpu" | "webgpu";
  if (state.worker && state.workerBackend === backend) return state.worker;
  // A new worker starts with the bundled weights: fine-tuning done in the old one is lost.
  const droppedTuning = state.worker !== null && state.tuned;
  if (state.worker) await state.worker.free().catch(() => {});
  state.worker = null;
  state.tuned = false;
  setStatus(`starting the ${backend} registrar`);
  const w = await RegistrarWorker.create({ backend, fallback: "cpu" });
  state.worker = w;
  state.workerBackend = backend;
  const notes: string[] = [];
  if (w.backend !== backend) notes.push(`WebGPU did not start (${w.fallbackReason ?? "the package gave no reason"}); running on ${w.backend}.`);
  if (droppedTuning) notes.push(`The ${w.backend} registrar started with the bundled weights: the fine-tuned weights of the previous backend were dropped (fine-tune again to use them).`);
  state.workerNotes = notes;
  showBackendNote(notes);
  return w;
}

/** The note under the backend selector: `notes`, after the page's own (no WebGPU here). */
function showBackendNote(notes: string[]) {
  $("backend-note").textContent = ["gpu" in navigator ? "" : NO_GPU_NOTE, ...notes].filter(Boolean).join(" ");
}

/** A new selection: the note about the other backend goes, and a switch that will drop
 * fine-tuned weights says so before the next run does it. */
function backendSelected() {
  const backend = ($("backend") as HTMLSelectElement).value;
  if (state.worker && backend === state.workerBackend) return showBackendNote(state.workerNotes);
  showBackendNote(state.worker && state.tuned
    ? [`Switching to ${backend} starts a new registrar with the bundled weights at the next run: the fine-tuned weights will be dropped.`]
    : []);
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
  $("timings").textContent = formatTimings(r.timingsMs);
  showPose(r.cameraFromModel);
}

/**
 * The stage times. `fpfh` and `verify` are parts of `method` (the package's timingsMs); under
 * a learned method's default `verify: "icp"` the ICP of each hypothesis runs in `verify`, so
 * `refine` is near 0 although ICP moved the pose: said so, instead of a bare "refine 0".
 */
function formatTimings(t: Record<string, number>): string {
  const ms = (k: string) => t[k].toFixed(0);
  const parts = [t.fpfh !== undefined ? `FPFH ${ms("fpfh")}` : "", t.verify !== undefined ? `verify ${ms("verify")}, its ICP included` : ""].filter(Boolean);
  const out: string[] = [];
  for (const k of Object.keys(t)) {
    if (k === "fpfh" || k === "verify") continue;
    if (k === "method" && parts.length) out.push(`method ${ms(k)} (of which ${parts.join("; ")})`);
    else if (k === "refine" && t.verify !== undefined && t.refine < 1) out.push(`refine ${ms(k)} (the ICP ran in verify)`);
    else out.push(`${k} ${ms(k)}`);
  }
  return out.join(", ");
}

function showPose(m: Float32Array) {
  const { rotation: R, translation: t } = poseToBop(m);
  $("bop-r").textContent = R.map((x: number) => x.toFixed(5)).join(" ");
  $("bop-t").textContent = t.map((x: number) => x.toFixed(3)).join(" ");
  $("pose").textContent = Array.from(m).map((x) => String(Number(x.toPrecision(7)))).join(" ");
  // Only the ground truth of this model's object (pickGt): another object's would score it
  // against the wrong pose.
  if (state.gt && state.mesh) {
    const mesh = modelMesh();
    const rot = rotationErrorDeg(m, state.gt.cameraFromModel);
    const tr = Math.hypot(m[12] - state.gt.cameraFromModel[12], m[13] - state.gt.cameraFromModel[13], m[14] - state.gt.cameraFromModel[14]);
    const d = state.diameter ?? meshDiameter();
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
  const cam = shownCamera();
  const w = state.rgb?.width ?? state.depth?.width ?? 0;
  const h = state.rgb?.height ?? state.depth?.height ?? 0;
  setOverlayPosed(false);
  if (!w || !h) {
    // No image (a point cloud observation): no stale picture either.
    canvas.width = canvas.height = 0;
    return;
  }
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
  setOverlayPosed(true);
  const samples = overlaySamples();
  g.fillStyle = "rgba(255, 150, 40, 0.55)";
  const [fx, , cx, , fy, cy] = cam.K;
  for (let i = 0; i < samples.length; i += 3) {
    const [x, y, z] = transformPoint(state.pose, samples[i], samples[i + 1], samples[i + 2]);
    if (z <= 0) continue;
    g.fillRect(fx * (x / z) + cx - 1, fy * (y / z) + cy - 1, 2, 2);
  }
}

/** For tests: whether the overlay shows a posed model. */
function setOverlayPosed(on: boolean) {
  (window as unknown as { __overlayPosed: boolean }).__overlayPosed = on;
}

/** Runs one job at a time (a second is refused with a message, which goes when the running
 * one ends), with the cancel button wired to its signal; errors and cancellation end in the
 * status line, with the progress bar back at 0. Resolves to whether the job succeeded. */
async function job(body: (signal: AbortSignal) => Promise<void>): Promise<boolean> {
  if (state.running) {
    $("error-message").textContent = BUSY;
    return false;
  }
  clearErrors();
  const controller = new AbortController();
  state.running = controller;
  let ended = () => {};
  state.ended = new Promise((resolve) => (ended = resolve));
  ($("cancel") as HTMLButtonElement).disabled = false;
  try {
    await body(controller.signal);
    return true;
  } catch (e) {
    ($("progress") as HTMLProgressElement).value = 0;
    const err = e as { name?: string; code?: string };
    if (err?.name === "AbortError" || err?.code === "ABORTED") setStatus("cancelled");
    else {
      $("error-message").textContent = describe(e);
      setStatus("error");
    }
    return false;
  } finally {
    state.running = null;
    ($("cancel") as HTMLButtonElement).disabled = true;
    if ($("error-message").textContent === BUSY) $("error-message").textContent = "";
    ended();
  }
}

/** Cancels the running job, if any, and waits for its end (its result is dropped). */
async function cancelRunning() {
  while (state.running) {
    state.running.abort();
    await state.ended;
  }
}

/** A result may be shown only for the inputs it was computed from, and not after a cancel
 * (the worker may have finished just before the abort reached it). */
function checkCurrent(signal: AbortSignal, since: number) {
  if (signal.aborted) throw abortError();
  if (state.inputs !== since)
    throw new Error("the model or the observation changed during the run: its result was dropped (run again)");
}

const NO_START_POSE = "ICP refines the shown pose: run a global method or move the model with the gizmo first";

/** The method a `register(kind)` runs. */
const methodOf = (kind: "run" | "refine") => (kind === "refine" ? "icp" : ($("method") as HTMLSelectElement).value);

/** The registration itself, inside a `job`; `since`: the inputs' version its result is for
 * and `start` the pose ICP refines (a fine-tune passes those of its own start: it cleared
 * the shown pose before training). */
async function register(kind: "run" | "refine", signal: AbortSignal, since = state.inputs, start = state.pose) {
  const value = methodOf(kind);
  // ICP starts from the shown pose: taken before the result is cleared, and shown again when
  // the refinement ends without a pose (it may be the user's, set with the gizmo).
  const init = value === "icp" ? start : null;
  if (value === "icp" && !init) throw new Error(NO_START_POSE);
  clearResult();
  const progress = $("progress") as HTMLProgressElement;
  try {
    const mesh = modelMesh();
    const scene = scenePoints();
    const w = await ensureWorker();
    setStatus(`running ${value}`);
    const onProgress = (e: { stage: string; step: number; steps: number; done?: number; total?: number }) => {
      // A stage that refines many ICP starts reports its slices: the bar moves within it.
      const within = e.done !== undefined && e.total ? e.done / e.total : 0;
      progress.value = (e.step + within) / Math.max(e.steps, 1);
      // The last event's stage is "done" while the result is still to be shown: the status
      // says "done" only once the job has ended.
      const count = e.done !== undefined ? ` (${e.done} of ${e.total} ICP starts)` : "";
      setStatus(`running ${value}: ${e.stage === "done" ? "finishing" : e.stage}${count}`);
    };
    const t0 = performance.now();
    let r;
    if (init) {
      state.view?.setBefore(init);
      r = await w.refinePose(copyMesh(mesh), scene.slice(), { initCameraFromModel: init, signal, onProgress });
    } else {
      const o = methodOptions(value);
      r = await w.register(copyMesh(mesh), scene.slice(), { method: o.method as "bpnet", refine: o.refine, signal, onProgress });
    }
    checkCurrent(signal, since);
    progress.value = 1;
    showResult(r as never);
    (window as unknown as { __lastRunMs: number }).__lastRunMs = performance.now() - t0;
    setStatus(`${value}: done`);
  } catch (e) {
    if (init && state.inputs === since) keepPose(init);
    throw e;
  }
}

/** Shows `m` as the current pose again (a refinement from it failed or was cancelled). */
function keepPose(m: Float32Array) {
  state.pose = m;
  state.view?.setBefore(null);
  state.view?.setAfter(m);
  showPose(m);
}

const runRegistration = (kind: "run" | "refine") => job((signal) => register(kind, signal));

/** The latest sample pick: picks made while a job is being cancelled all wait for its end,
 * and only the latest goes on (an earlier one would load its object under the later pick). */
let sampleRequest = 0;

/** Loads sample object `obj` as a job. A running job is cancelled first: its result would be
 * drawn with the new mesh and scored against the new object's ground truth. Resolves to false
 * when the load failed, was cancelled or was superseded by a later pick. */
async function loadSample(obj: number): Promise<boolean> {
  const token = ++sampleRequest;
  if (state.running) setStatus(`cancelling the running job to load object ${obj}`);
  await cancelRunning();
  if (token !== sampleRequest) return false;
  const ok = await job(async (signal) => {
    try {
      await sampleInto(obj, signal);
    } catch (e) {
      const err = e as { name?: string; code?: string };
      if (signal.aborted || err?.name === "AbortError" || err?.code === "ABORTED") throw e;
      // A failed load changed nothing: the error says which object failed and what stays.
      const kept = state.sampleObj === null ? "no sample is loaded" : `the page keeps what it had (the sample loaded last is object ${state.sampleObj})`;
      throw new Error(`the LM-O sample object ${obj} could not be loaded: ${describe(e).replace("<bytes>", "a sample file")}; ${kept}`);
    }
  });
  // The selector names what is loaded, not a pick that failed or was cancelled (a later pick,
  // which superseded this one, sets it itself).
  if (!ok && token === sampleRequest) showLoadedSample();
  return ok;
}

/** The selector back on the sample object loaded last, or on none. */
function showLoadedSample() {
  const sel = $("object") as HTMLSelectElement;
  if (state.sampleObj === null) sel.selectedIndex = -1;
  else sel.value = String(state.sampleObj);
}

async function fetchText(url: string, signal: AbortSignal): Promise<string> {
  const r = await fetch(url, { signal });
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
  return r.text();
}

async function sampleInto(obj: number, signal: AbortSignal) {
  setStatus(`loading the LM-O sample, object ${obj}`);
  const s = `${SAMPLE}/test/000002`;
  const [meshBytes, depthBytes, camText, gtText, infoText, rgb] = await Promise.all([
    fetchBytes(`${SAMPLE}/models/obj_${String(obj).padStart(6, "0")}.ply`, signal),
    fetchBytes(`${s}/depth/000003.png`, signal),
    fetchText(`${s}/scene_camera.json`, signal),
    fetchText(`${s}/scene_gt.json`, signal),
    fetchText(`${SAMPLE}/models/models_info.json`, signal),
    fetchBytes(`${s}/rgb/000003.png`, signal)
      .then((b) => createImageBitmap(new Blob([b], { type: "image/png" })))
      .catch(() => null),
  ]);
  if (signal.aborted) throw abortError();
  // From here on all is synchronous: a cancelled load has changed nothing.
  const mesh = loadMesh(meshBytes, "ply") as Mesh;
  const depth = readDepthPng(depthBytes) as Depth;
  const camera = parseCamera(camText, 3);
  const modelsInfo = JSON.parse(infoText);
  const gtFile = JSON.parse(gtText);
  // The sample has no mask_visib/: the object's visible mask as the BOP toolkit computes it
  // from the ground truth (a labelling tool would use a segmentation instead). Computed before
  // the page's state changes, so that a failure leaves the page as it was.
  const entry = (gtFile?.["3"] as { obj_id: number; cam_R_m2c: number[]; cam_t_m2c: number[] }[] | undefined)?.find((o) => o.obj_id === obj);
  const mask = entry
    ? (visibleMask(mesh, depth, { K: camera.K, depthScale: camera.depthScale, cameraFromModel: poseFromBop(entry.cam_R_m2c, entry.cam_t_m2c), delta: 15 }) as Uint8Array)
    : null;
  state.modelsInfo = modelsInfo;
  state.gtFile = gtFile;
  state.gtUploaded = false;
  state.mesh = mesh;
  state.meshUnitScale = 1;
  ($("model-unit") as HTMLSelectElement).value = "mm";
  state.depth = depth;
  state.depthIsSample = true;
  state.sampleSize = { width: depth.width, height: depth.height };
  state.cloud = null;
  state.rgb = rgb;
  state.cameraText = camText;
  state.cameraIsSample = true;
  fillForm(camera, "sample");
  setImageId(3);
  ($("obj-id") as HTMLInputElement).value = String(obj);
  state.objId = obj;
  pickGt();
  state.mask = state.gt ? mask : null;
  state.maskOf = state.gt ? obj : null;
  // The file inputs would still name files the sample has replaced.
  resetFileInputs(...FILE_INPUTS);
  inputsChanged();
  state.view?.setModel(mesh);
  state.sampleObj = obj;
  showObservation();
  setStatus("sample loaded");
}

/**
 * The ground truth of the model's object in the chosen image, or none. Never another
 * object's: a model whose object is unknown (an uploaded mesh with no "object id") gets no
 * ground-truth errors rather than the first entry's.
 */
function pickGt() {
  const list = state.gtFile?.[String(imageId())];
  const entry = state.objId == null ? undefined : list?.find((o) => o.obj_id === state.objId);
  state.gt = entry ? { cameraFromModel: poseFromBop(entry.cam_R_m2c, entry.cam_t_m2c), objId: entry.obj_id } : null;
  // The object's diameter and symmetry (models_info.json), whichever way its model came (the
  // sample, an uploaded obj_000010.ply, an "object id" typed in): a symmetric object (the
  // LM-O egg box and glue) is scored with ADD-S. An object it lacks: the mesh's own diameter.
  const info = entry ? state.modelsInfo?.[String(entry.obj_id)] : undefined;
  state.diameter = typeof info?.diameter === "number" ? info.diameter : null;
  state.symmetric = Boolean(info?.symmetries_discrete?.length || info?.symmetries_continuous?.length);
  $("gt-note").textContent = gtNote();
}

/** Which ground truth the errors are computed against, or why there are none. */
function gtNote(): string {
  const im = imageId();
  if (state.gt)
    return `object ${state.gt.objId} in image ${im} (the errors are against it; ${state.symmetric ? "ADD-S: the object is symmetric" : "ADD"})`;
  if (!state.gtFile) return "none loaded: no errors are computed (load a scene_gt.json to score the result)";
  if (!state.gtFile[String(im)]) return `none for image ${im}: no errors are computed`;
  if (state.objId == null) return "no ground truth for this model: its object id is unknown (set \"object id\" by the model)";
  return `none for object ${state.objId} in image ${im}: no errors are computed`;
}

/** The object id of a BOP model file name (obj_000006.ply → 6), or null. */
function bopObjectId(name: string): number | null {
  const m = /^obj_0*(\d+)\.[a-z]+$/i.exec(name);
  return m ? Number(m[1]) : null;
}

/**
 * The model's object is `id` (null: unknown): its ground truth is picked, and a mask that was
 * computed from another object's ground truth goes. Returns a note saying what was dropped.
 */
function setObject(id: number | null): string {
  state.objId = id;
  pickGt();
  if (state.maskOf === null || state.maskOf === id) return "";
  const was = state.maskOf;
  state.mask = null;
  state.maskOf = null;
  inputsChanged();
  showObservation();
  return `The mask of object ${was} (computed from its ground truth) was dropped: the whole depth image is the observation now (load a mask PNG to restrict it).`;
}

function download(name: string, text: string) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type: "application/json" }));
  a.download = name;
  a.click();
  URL.revokeObjectURL(a.href);
}

/** A new depth image or point cloud replaces the other, with what came with it. */
function dropObservationExtras(keep: "depth" | "cloud"): string {
  // A cloud's frame need not be the depth camera's: that image's ground truth does not score
  // it. A depth PNG of the user's is another capture than the sample's image: the sample's
  // ground truth does not score it either, while a scene_gt.json the user loaded is kept (it
  // labels the user's captures). A scene_gt.json loaded afterwards scores either.
  const dropGt = state.gtFile !== null && (keep === "cloud" || !state.gtUploaded);
  const dropped = [state.mask ? "mask" : "", state.rgb ? "RGB" : "", dropGt ? "ground truth" : ""].filter(Boolean);
  state.mask = null;
  state.maskOf = null;
  state.rgb = null;
  resetFileInputs("mask-file", "rgb-file", keep === "depth" ? "cloud-file" : "depth-file");
  if (keep === "cloud") state.depth = null;
  else state.cloud = null;
  if (dropGt) {
    state.gtFile = null;
    state.gtUploaded = false;
    resetFileInputs("gt-file");
  }
  pickGt();
  return dropped.length
    ? `The previous ${dropped.join(", ")} went with the old observation${dropGt ? " (load this capture's scene_gt.json to score the result)" : ""}.`
    : "";
}

function bindFiles() {
  /** `f` loads the file; what it returns is a note shown under the input. */
  const on = (id: string, f: (bytes: Uint8Array, name: string) => Promise<string | void> | string | void) => {
    const input = $(id) as HTMLInputElement;
    input.addEventListener("change", async () => {
      fieldError(id, "");
      note(id, "");
      const bytes = await fileBytes(input);
      if (!bytes) return;
      const name = input.files![0].name;
      try {
        note(id, (await f(bytes, name)) ?? "");
        setStatus(`${name} loaded`);
      } catch (e) {
        // A refused file is not used (the handlers change nothing before they succeed): the
        // input must not go on naming it.
        input.value = "";
        fieldError(id, describeFile(e, name));
        setStatus("error");
      }
    });
  };
  on("model-file", (b, name) => {
    const format = ext(name);
    if (!["off", "ply", "obj", "stl"].includes(format)) throw new Error(`unknown mesh format .${format} (OFF, PLY, OBJ, STL)`);
    state.mesh = loadMesh(b, format as "ply") as Mesh;
    inputsChanged();
    state.view?.setModel(modelMesh());
    // A BOP model file (obj_000006.ply) names its object, so its ground truth applies; any
    // other file's object is unknown until "object id" is set.
    const id = bopObjectId(name);
    ($("obj-id") as HTMLInputElement).value = id === null ? "" : String(id);
    const dropped = setObject(id);
    return [id === null ? "Object id unknown: no ground-truth errors until you set it." : `Object ${id}, from the file name.`, dropped].filter(Boolean).join(" ");
  });
  on("depth-file", (b) => {
    const depth = readDepthPng(b) as Depth;
    state.depth = depth;
    state.depthIsSample = false;
    const dropped = dropObservationExtras("depth");
    // Intrinsics still the sample's are cleared (another image size) or said (the same one).
    const cleared = sampleIntrinsicsForDepth(depth);
    inputsChanged();
    showObservation();
    return [dropped, cleared].filter(Boolean).join(" ");
  });
  on("camera-file", (b) => {
    const text = new TextDecoder().decode(b);
    fillForm(parseCamera(text, imageId()), "file");
    state.cameraText = text;
    state.cameraIsSample = false;
    inputsChanged();
    showObservation();
  });
  on("mask-file", (b) => {
    const m = readMaskPng(b) as { width: number; height: number; data: Uint8Array };
    if (state.depth && (m.width !== state.depth.width || m.height !== state.depth.height))
      throw new Error(`the mask is ${m.width}×${m.height}, the depth image ${state.depth.width}×${state.depth.height}`);
    state.mask = m.data;
    state.maskOf = null;
    inputsChanged();
    showObservation();
  });
  on("cloud-file", (b, name) => {
    const format = ext(name);
    if (!["ply", "pcd"].includes(format)) throw new Error(`unknown cloud format .${format} (PLY, PCD)`);
    state.cloud = loadCloud(b, format as "ply") as Float32Array;
    const dropped = dropObservationExtras("cloud");
    inputsChanged();
    showObservation();
    return dropped;
  });
  on("rgb-file", async (b, name) => {
    state.rgb = await createImageBitmap(new Blob([b], { type: ext(name) === "png" ? "image/png" : "image/jpeg" }));
    drawOverlay();
  });
  on("gt-file", (b) => {
    // Checked before it replaces anything: a refused file leaves the earlier ground truth.
    const file = JSON.parse(new TextDecoder().decode(b));
    if (typeof file !== "object" || file === null || Array.isArray(file))
      throw new Error("not a BOP scene_gt.json (an object of image ids)");
    const list = file[String(imageId())];
    if (!Array.isArray(list)) {
      const ids = Object.keys(file).slice(0, 5).join(", ");
      throw new Error(`no ground truth for image ${imageId()} in this file (it has images ${ids || "none"}${Object.keys(file).length > 5 ? "…" : ""}); set "image" first`);
    }
    type Entry = { obj_id?: unknown; cam_R_m2c?: unknown[]; cam_t_m2c?: unknown[] } | null;
    const bad = (list as Entry[]).find((o) => !o || typeof o.obj_id !== "number" || !Array.isArray(o.cam_R_m2c) || o.cam_R_m2c.length !== 9 || !Array.isArray(o.cam_t_m2c) || o.cam_t_m2c.length !== 3);
    if (bad) throw new Error(`image ${imageId()}: each entry needs obj_id, cam_R_m2c (9 numbers) and cam_t_m2c (3)`);
    state.gtFile = file;
    state.gtUploaded = true;
    pickGt();
    if (state.pose) showPose(state.pose);
  });
  ($("model-unit") as HTMLSelectElement).addEventListener("change", (e) => {
    state.meshUnitScale = (e.target as HTMLSelectElement).value === "m" ? 1000 : 1;
    inputsChanged();
    if (state.mesh) state.view?.setModel(modelMesh());
  });
}

/** The form fields that are not files: intrinsics, image id, object id. */
function bindFields() {
  for (const id of INTRINSICS)
    $(id).addEventListener("change", () => {
      // A typed value is the user's, no longer the sample's (`intrinsicsNote`).
      state.sampleFields.delete(id);
      // New intrinsics move the back-projected points: the shown pose was for the old ones.
      inputsChanged();
      showObservation();
    });
  $("im-id").addEventListener("change", imageChanged);
  $("obj-id").addEventListener("change", () => {
    fieldError("obj-id", "");
    const raw = ($("obj-id") as HTMLInputElement).value.trim();
    const id = raw === "" ? null : Number(raw);
    if (id !== null && (!Number.isInteger(id) || id < 1)) {
      fieldError("obj-id", `object id must be a whole number from 1 (the BOP obj_id), not ${raw}`);
      return;
    }
    note("model-file", setObject(id));
    if (state.pose) showPose(state.pose);
  });
}

/** "image" is the loaded depth image's id: it selects that image's camera (from the camera
 * file) and ground truth. */
function imageChanged() {
  fieldError("im-id", "");
  const raw = ($("im-id") as HTMLInputElement).value.trim();
  const id = Number(raw);
  if (raw === "" || !Number.isInteger(id) || id < 0) {
    fieldError("im-id", `image must be a whole number from 0 (an image id of scene_camera.json / scene_gt.json), not ${raw || "empty"}; it stays ${state.imId}`);
    setImageId(state.imId);
    return;
  }
  // The intrinsics form and the ground truth stay of one image: an image the camera file has
  // no camera for is refused (the field goes back), rather than scoring the new image's
  // ground truth with the old image's camera.
  let camera: Camera | null = null;
  if (state.cameraText) {
    try {
      camera = parseCamera(state.cameraText, id);
    } catch (e) {
      fieldError("im-id", `the camera file: ${describe(e)}; "image" stays ${state.imId}`);
      setImageId(state.imId);
      return;
    }
  }
  if (camera) fillForm(camera, state.cameraIsSample ? "sample" : "file");
  setImageId(id);
  pickGt();
  inputsChanged();
  showObservation();
}

/** The iterations field, 1 to 500 (0 or an empty field is refused, not replaced). */
function fineTuneIterations(): number {
  const raw = ($("ft-iters") as HTMLInputElement).value.trim();
  const n = Number(raw);
  if (raw === "" || !Number.isInteger(n) || n < 1 || n > 500)
    throw new Error(`fine-tune iterations must be a whole number from 1 to 500, not ${raw || "empty"}`);
  return n;
}

/** Fine-tunes on the loaded mesh with a live loss chart, then registers again. */
const fineTune = () => job(async (signal) => {
  const iters = fineTuneIterations();
  const since = state.inputs;
  // "ICP from the current pose" refines the pose shown now: taken before the result is
  // cleared (and refused before the training, not after it, when there is none).
  const start = methodOf("run") === "icp" ? state.pose : null;
  if (methodOf("run") === "icp" && !start) throw new Error(NO_START_POSE);
  try {
    await train(iters, signal);
  } catch (e) {
    // A failed or cancelled training leaves the pose to refine on screen (it may be the
    // user's, set with the gizmo), as a failed refinement does.
    if (start && state.inputs === since) keepPose(start);
    throw e;
  }
  await register("run", signal, since, start);
});

/** The fine-tuning of `fineTune`, with the loss chart (the shown result is cleared first). */
async function train(iters: number, signal: AbortSignal) {
  clearResult();
  const chart = $("loss-chart") as HTMLCanvasElement;
  const g = chart.getContext("2d")!;
  g.clearRect(0, 0, chart.width, chart.height);
  const losses: number[] = [];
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
  state.tuned = true;
}

/** TEASER++ and FGR are not broken on the sample, only weak there: said under the selector,
 * with how each fails there (FGR: an error, no pose; TEASER++: a wrong pose). */
function methodSelected() {
  const m = ($("method") as HTMLSelectElement).value;
  $("method-note").textContent = /^(teaser|fgr)/.test(m)
    ? "TEASER++ and FGR match FPFH features of the whole model against a partial, noisy, occluded view: on the bundled LM-O frame they find the pose for few objects (BENCHMARKS.md), which is expected, not a fault. " +
      "FGR usually finds no pose there: it ends with the error \"FGR found no pose\" (REGISTRATION_FAILED), not a wrong pose. TEASER++ usually returns a pose, a wrong one: check it against the ground truth. " +
      "BPNet, PPF or RANSAC + ICP do better there."
    : "";
}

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
  }
  showBackendNote([]);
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
  (window as unknown as { __observed: () => unknown }).__observed = () => state.view?.observedStats() ?? null;
  (window as unknown as { __gizmoMode: () => string }).__gizmoMode = () => state.view?.gizmoMode ?? "";
  (window as unknown as { __scoring: () => unknown }).__scoring = () => ({ symmetric: state.symmetric, diameter: state.diameter });
  bindFiles();
  bindFields();
  $("load-sample").addEventListener("click", () => {
    // Nothing selected (no sample has loaded yet): there is no object to load.
    if (!sel.value) {
      $("error-message").textContent = "pick an LM-O object in the selector to load the sample";
      return;
    }
    void loadSample(Number(sel.value));
  });
  sel.addEventListener("change", () => $("load-sample").click());
  $("run-button").addEventListener("click", () => void runRegistration("run"));
  $("refine").addEventListener("click", () => void runRegistration("refine"));
  $("cancel").addEventListener("click", () => state.running?.abort());
  $("finetune").addEventListener("click", () => void fineTune());
  $("backend").addEventListener("change", backendSelected);
  $("method").addEventListener("change", methodSelected);
  methodSelected();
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
    if (state.objId == null) {
      $("error-message").textContent = "the model's object id is unknown: set \"object id\" by the model to export a scene_gt.json entry";
      return;
    }
    const { rotation: R, translation: t } = poseToBop(state.pose);
    const im = String(imageId());
    download("scene_gt.json", JSON.stringify({ [im]: [{ cam_R_m2c: R, cam_t_m2c: t, obj_id: state.objId }] }, null, 1));
  });
  if (!(await loadSample(5))) return;
  ensureWorker().then(() => setStatus("ready")).catch((e) => { $("error-message").textContent = describe(e); setStatus("error"); });
}

main().catch((e) => {
  $("error-message").textContent = describe(e);
  setStatus("error");
});
