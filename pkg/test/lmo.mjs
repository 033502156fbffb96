// Shared helpers of the package tests: the LM-O sample (../shared/data, or $REALREG_DATA)
// loaded through the built package itself, and small pose math (column-major 4×4).
import { existsSync, readFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { loadMesh, readDepthPng, depthToPoints, visibleMask, poseFromBop } from "realreg";

const here = path.dirname(fileURLToPath(import.meta.url));
export const DATA = process.env.REALREG_DATA ?? path.resolve(here, "../../../shared/data");
export const LMO = path.join(DATA, "bop_lmo_sample");

export function lmoFile(rel) {
  const p = path.join(LMO, rel);
  // Real-data tests never pass silently: a missing file fails with its path.
  if (!existsSync(p)) throw new Error(`real-data file ${p} is missing (set REALREG_DATA to override)`);
  return p;
}

/** Object `obj` of scene 2 image 3: mesh, depth, K, GT pose, visible mask, scene points. */
export function lmoObject(obj = 5, scene = 2, im = 3) {
  const s = String(scene).padStart(6, "0");
  const mesh = loadMesh(readFileSync(lmoFile(`models/obj_${String(obj).padStart(6, "0")}.ply`)), "ply");
  const depth = readDepthPng(readFileSync(lmoFile(`test/${s}/depth/${String(im).padStart(6, "0")}.png`)));
  const cam = JSON.parse(readFileSync(lmoFile(`test/${s}/scene_camera.json`), "utf8"))[String(im)];
  const gt = JSON.parse(readFileSync(lmoFile(`test/${s}/scene_gt.json`), "utf8"))[String(im)].find((o) => o.obj_id === obj);
  const info = JSON.parse(readFileSync(lmoFile("models/models_info.json"), "utf8"))[String(obj)];
  const gtPose = poseFromBop(gt.cam_R_m2c, gt.cam_t_m2c);
  const K = cam.cam_K;
  // No mask_visib/ in the sample: the visible mask as the BOP toolkit computes it (δ = 15 mm).
  const mask = visibleMask(mesh, depth, { K, depthScale: cam.depth_scale, cameraFromModel: gtPose, delta: 15 });
  const points = depthToPoints(depth, { K, depthScale: cam.depth_scale, mask });
  return { mesh, depth, K, depthScale: cam.depth_scale, gt, gtPose, mask, points, diameter: info.diameter };
}

export function mul(a, b) {
  const o = new Float32Array(16);
  for (let c = 0; c < 4; c++)
    for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
  return o;
}

export function axisAngle(axis, deg, t = [0, 0, 0]) {
  const n = Math.hypot(...axis);
  const [x, y, z] = axis.map((v) => v / n);
  const a = (deg * Math.PI) / 180;
  const c = Math.cos(a), s = Math.sin(a), C = 1 - c;
  // prettier-ignore
  return new Float32Array([
    c + x * x * C, y * x * C + z * s, z * x * C - y * s, 0,
    x * y * C - z * s, c + y * y * C, z * y * C + x * s, 0,
    x * z * C + y * s, y * z * C - x * s, c + z * z * C, 0,
    t[0], t[1], t[2], 1,
  ]);
}

export function apply(m, x, y, z) {
  return [m[0] * x + m[4] * y + m[8] * z + m[12], m[1] * x + m[5] * y + m[9] * z + m[13], m[2] * x + m[6] * y + m[10] * z + m[14]];
}

/** ADD: mean distance between the model vertices under two poses. */
export function add(vertices, est, gt) {
  let sum = 0;
  const n = vertices.length / 3;
  for (let i = 0; i < n; i++) {
    const [x, y, z] = [vertices[3 * i], vertices[3 * i + 1], vertices[3 * i + 2]];
    const a = apply(est, x, y, z), b = apply(gt, x, y, z);
    sum += Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
  }
  return sum / n;
}

/** The start pose of the native test: 5° about (1, 1, 0.3) in the model frame, then
 * (6, −4, 6.93) mm in the camera frame (≈ 10 mm). */
export function perturbed(gtPose) {
  return mul(axisAngle([0, 0, 1], 0, [6, -4, 6.93]), mul(gtPose, axisAngle([1, 1, 0.3], 5)));
}

/** Rotation part is orthonormal with det +1, all finite. */
export function isRigid(m, tol = 1e-3) {
  if (!(m instanceof Float32Array) || m.length !== 16 || ![...m].every(Number.isFinite)) return false;
  const col = (c) => [m[c * 4], m[c * 4 + 1], m[c * 4 + 2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const [a, b, c] = [col(0), col(1), col(2)];
  const cross = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  return (
    Math.abs(dot(a, a) - 1) < tol && Math.abs(dot(b, b) - 1) < tol && Math.abs(dot(c, c) - 1) < tol &&
    Math.abs(dot(a, b)) < tol && Math.abs(dot(a, c)) < tol && Math.abs(dot(b, c)) < tol &&
    Math.abs(dot(cross, c) - 1) < tol && m[3] === 0 && m[7] === 0 && m[11] === 0 && m[15] === 1
  );
}

export async function expectCode(promiseOrFn, code, re) {
  let err;
  try {
    const r = typeof promiseOrFn === "function" ? promiseOrFn() : promiseOrFn;
    await r;
  } catch (e) {
    err = e;
  }
  if (!err) throw new Error(`expected an error with code ${code}, got none`);
  if (!(err instanceof Error)) throw new Error(`expected an Error, got ${typeof err}: ${String(err)}`);
  if (err.code !== code) throw new Error(`expected code ${code}, got ${err.code}: ${err.message}`);
  if (!err.message) throw new Error("the error has no message");
  if (re && !re.test(err.message)) throw new Error(`message ${JSON.stringify(err.message)} does not match ${re}`);
  return err;
}

/** Runs `run({ signal, onProgress })` and aborts it (with `reason`) when progress reports
 * `stage`; expects an ABORTED error (its message matching `re`, when given) and returns it
 * with the stages progress reported. */
export async function abortAtStage(run, stage, reason, re) {
  const c = new AbortController();
  const seen = [];
  const onProgress = (e) => {
    seen.push(e.stage);
    if (e.stage === stage) c.abort(reason);
  };
  const error = await expectCode(run({ signal: c.signal, onProgress }), "ABORTED", re);
  return { error, seen };
}
