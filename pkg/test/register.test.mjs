// Registration through the built package on the real LM-O frame (object 5, scene 2, image 3):
// classical ICP from a start 5° / 10 mm off the ground truth lands within ADD-0.1d (the
// native test's settings: 6 mm voxels, 20 mm correspondences); BPNet returns a valid pose
// (or, with the random stand-in weights, a clean REGISTRATION_FAILED); progress, abort,
// bad input and recovery.
import { test } from "node:test";
import assert from "node:assert/strict";
import { Registrar, ERROR_CODES } from "realreg";
import { lmoObject, perturbed, add, isRigid, expectCode, mul, abortAtStage, axisAngle, apply } from "./lmo.mjs";

const o = lmoObject(5);
const reg = await Registrar.create();
const trained = !reg.weights?.notes?.random_init;
const start = perturbed(o.gtPose);

test("bundled weights load by default", () => {
  assert.equal(reg.backend, "cpu");
  assert.equal(reg.weights.model, "bpnet");
  assert.equal(reg.weights.preset, "small");
});

test("ICP from a start 5° / 10 mm off GT lands within ADD-0.1d", async () => {
  const a0 = add(o.mesh.vertices, start, o.gtPose);
  const r = await reg.register(o.mesh, o.points, {
    method: "icp",
    refine: "none",
    initCameraFromModel: start,
    voxelSize: 6,
    maxCorrespondenceDistance: 20,
  });
  const a1 = add(o.mesh.vertices, r.cameraFromModel, o.gtPose);
  assert.ok(a1 < 0.1 * o.diameter, `ADD ${a0.toFixed(2)} → ${a1.toFixed(2)} mm, threshold ${0.1 * o.diameter}`);
  assert.ok(a1 < 0.5 * a0, `ADD ${a0} → ${a1}`);
  assert.ok(r.fitness > 0.2 && r.fitness <= 1 && r.inliers > 100 && r.inlierRmse > 0 && r.inlierRmse < 20);
  assert.ok(r.confidence > 0.25 && r.confidence <= 1 && r.lowConfidence === false, `confidence ${r.confidence}`);
  assert.equal(r.method, "icp");
  assert.equal(r.refine, null);
  assert.equal(r.voxelSize, 6);
  assert.equal(r.maxCorrespondenceDistance, 20);
  assert.ok(r.modelPoints > r.targetPoints && r.targetPoints > 300);
  assert.ok(r.timingsMs.total > 0 && r.timingsMs.method > 0);
  assert.equal(r.timingsMs.fpfh, undefined, "ICP computes no FPFH");
  // cameraFromModel is column-major and agrees with the BOP rotation / translation.
  assert.ok(isRigid(r.cameraFromModel));
  const m = r.cameraFromModel;
  assert.deepEqual(r.translation, [m[12], m[13], m[14]]);
  assert.deepEqual(r.rotation, [m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]]);
});

test("a pose that explains nothing of the observation is no pose: REGISTRATION_FAILED", async () => {
  // The start moved two diameters sideways: ICP finds no target point within 20 mm, so it
  // ends where it started, supported by nothing (until session 18 that came back as a pose
  // flagged low-confidence).
  const far = Float32Array.from(start);
  far[12] += 2 * o.diameter;
  const opts = { method: "icp", refine: "none", initCameraFromModel: far, voxelSize: 6, maxCorrespondenceDistance: 20 };
  await expectCode(reg.register(o.mesh, o.points, opts), "REGISTRATION_FAILED", /found no pose/);
});

test("refinePose and ICP refinement after a method", async () => {
  const r = await reg.refinePose(o.mesh, { points: o.points }, { initCameraFromModel: start, voxelSize: 6, maxCorrespondenceDistance: 20 });
  assert.ok(add(o.mesh.vertices, r.cameraFromModel, o.gtPose) < 0.1 * o.diameter);
  const p = await reg.refinePose(o.mesh, o.points, { initCameraFromModel: Array.from(start), method: "icp-plane", voxelSize: 6, maxCorrespondenceDistance: 20 });
  assert.equal(p.method, "icp-plane");
  assert.ok(add(o.mesh.vertices, p.cameraFromModel, o.gtPose) < 0.1 * o.diameter);
  const c = await reg.register(o.mesh, o.points, { method: "icp", refine: "icp", initCameraFromModel: start });
  assert.equal(c.refine, "icp");
  assert.ok(c.coarse && isRigid(c.coarse.cameraFromModel));
});

test("the global classical methods run on the real frame (accuracy as it comes)", async () => {
  // DESIGN.md: FPFH-based methods are expected to fail on this frame; check they answer.
  for (const [method, ransac] of [["fgr"], ["ransac", "lo"], ["ransac", "open3d"], ["teaser"]]) {
    const opts = { method, ransac, refine: "icp", seed: 1, iterations: method === "ransac" ? 5000 : undefined };
    try {
      const r = await reg.register(o.mesh, o.points, opts);
      assert.ok(isRigid(r.cameraFromModel), method);
      // FPFH's time is reported apart, as part of the method's.
      const t = r.timingsMs;
      assert.ok(t.fpfh > 0 && t.fpfh <= t.method, `${method}: fpfh ${t.fpfh} ms of ${t.method}`);
    } catch (e) {
      assert.equal(e.code, "REGISTRATION_FAILED", `${method}: ${e.message}`);
    }
  }
});

test("PPF registers the LM-O object within ADD-0.1d; its model table is reused", async () => {
  const t0 = performance.now();
  const r = await reg.register(o.mesh, o.points, { method: "ppf", refine: "none" });
  const first = performance.now() - t0;
  const t1 = performance.now();
  const again = await reg.register(o.mesh, o.points, { method: "ppf", refine: "none" });
  const second = performance.now() - t1;
  const a = add(o.mesh.vertices, r.cameraFromModel, o.gtPose);
  console.log(`PPF on LM-O object 5: ADD ${a.toFixed(1)} mm; ${first.toFixed(0)} ms, then ${second.toFixed(0)} ms with the cached table`);
  assert.equal(r.method, "ppf");
  assert.ok(a < 0.1 * o.diameter, `ADD ${a} ≥ 0.1 d`);
  assert.deepEqual(Array.from(again.cameraFromModel), Array.from(r.cameraFromModel), "deterministic");
});

test("BPNet returns a valid pose on the LM-O object", async () => {
  const events = [];
  let r;
  try {
    r = await reg.register(o.mesh, o.points, { method: "bpnet", onProgress: (e) => events.push(e) });
  } catch (e) {
    // A random network may select fewer than 3 matches: then a clean error, not a trap.
    assert.ok(!trained, `trained weights must give a pose: ${e.code} ${e.message}`);
    assert.equal(e.code, "REGISTRATION_FAILED", e.message);
    return;
  }
  assert.ok(isRigid(r.cameraFromModel));
  assert.equal(r.method, "bpnet");
  assert.equal(r.refine, "icp");
  assert.ok(r.correspondences >= 3, `${r.correspondences} correspondences`);
  // The matches the pose came from: model-frame source → camera-frame target, 6 floats each;
  // under the coarse pose most of them land near their target (RANSAC's inliers).
  assert.ok(r.matches instanceof Float32Array && r.matches.length >= 18 && r.matches.length % 6 === 0, `matches ${r.matches?.length}`);
  if (trained) {
    const T = r.coarse.cameraFromModel;
    let near = 0;
    for (let k = 0; k < r.matches.length; k += 6) {
      const [x, y, z] = [r.matches[k], r.matches[k + 1], r.matches[k + 2]];
      const p = [0, 1, 2].map((i) => T[i] * x + T[4 + i] * y + T[8 + i] * z + T[12 + i]);
      const d = Math.hypot(p[0] - r.matches[k + 3], p[1] - r.matches[k + 4], p[2] - r.matches[k + 5]);
      if (d < 0.1 * o.diameter) near++;
    }
    assert.ok(near >= 0.8 * (r.matches.length / 6), `${near} of ${r.matches.length / 6} matches near their target`);
  }
  assert.deepEqual(events.map((e) => e.stage), ["prepare", "network", "verify", "refine", "done"]);
  assert.deepEqual(events.map((e) => e.step), [0, 1, 2, 3, 4]);
  assert.ok(events.every((e) => e.steps === 4));
  // Verification's time is its own entry and part of the method's.
  const t = r.timingsMs;
  assert.ok(t.verify >= 0 && t.verify <= t.method, `verify ${t.verify} ms of method ${t.method} ms`);
  // The pose puts the model in front of the camera, near the observation.
  assert.ok(r.translation[2] > 500 && r.translation[2] < 1500, `t = ${r.translation}`);
  if (trained) {
    const a = add(o.mesh.vertices, r.cameraFromModel, o.gtPose);
    console.log(`BPNet + ICP on LM-O object 5: ADD ${a.toFixed(1)} mm (0.1d = ${(0.1 * o.diameter).toFixed(1)})`);
    // The shipped weights register this object natively (crate/weights/MODEL_CARD.md): the
    // package must too, with the same preparation (the weights' own input sizes).
    assert.ok(a < 0.1 * o.diameter, `the trained weights through the package: ADD ${a} ≥ 0.1 d`);
  }
});

test("draws: further subsamplings of the network input keep the first draw's coarse pose", async () => {
  if (!trained) return;
  // Without verification (verify: "first") the coarse pose is the first draw's own.
  const one = await reg.register(o.mesh, o.points, { method: "bpnet", refine: "icp-flips", verify: "first" });
  const three = await reg.register(o.mesh, o.points, { method: "bpnet", refine: "icp-flips", draws: 3, verify: "first" });
  // Draw 0 is the usual input: the coarse pose is the same; the refinement sees more hypotheses
  // and keeps the best by view score, so the refined pose explains the view at least as well.
  assert.deepEqual(Array.from(three.coarse.cameraFromModel), Array.from(one.coarse.cameraFromModel));
  assert.ok(isRigid(three.cameraFromModel));
  assert.ok(three.confidence >= one.confidence - 1e-6, `${three.confidence} < ${one.confidence}`);
  assert.ok(add(o.mesh.vertices, three.cameraFromModel, o.gtPose) < 0.1 * o.diameter);
});

test("progress events arrive in order; abort stops with an AbortError", async () => {
  const events = [];
  await reg.register(o.mesh, o.points, { method: "icp", initCameraFromModel: start, onProgress: (e) => events.push(e) });
  // A classical method runs in stages too: its preparation, the method, its refinement.
  assert.deepEqual(events, [
    { stage: "prepare", step: 0, steps: 3 },
    { stage: "method", step: 1, steps: 3 },
    { stage: "refine", step: 2, steps: 3 },
    { stage: "done", step: 3, steps: 3 },
  ]);
  // Aborted before the start.
  const c0 = new AbortController();
  c0.abort();
  const e0 = await expectCode(reg.register(o.mesh, o.points, { method: "icp", signal: c0.signal }), "ABORTED");
  assert.equal(e0.name, "AbortError");
  // Aborted between BPNet's stages: no stage after the abort runs.
  const bpnet = (opts) => reg.register(o.mesh, o.points, { method: "bpnet", ...opts });
  const a1 = await abortAtStage(bpnet, "network", new Error("user cancelled"), /user cancelled/);
  assert.equal(a1.error.name, "AbortError");
  assert.deepEqual(a1.seen, ["prepare", "network"]);
  // Aborted as verification starts: no stage after it runs.
  const a3 = await abortAtStage(bpnet, "verify");
  assert.deepEqual(a3.seen, ["prepare", "network", "verify"]);
  // Without verification there is no verify stage, and without refinement no refine stage.
  const plain = [];
  const r4 = await reg.register(o.mesh, o.points, { method: "bpnet", verify: "first", refine: "none", onProgress: (e) => plain.push(e.stage) });
  assert.deepEqual(plain, ["prepare", "network", "done"]);
  assert.equal(r4.timingsMs.verify, undefined);
  // Aborted from a timer while the stages run (the signal is checked between them).
  const c2 = new AbortController();
  const p = reg.register(o.mesh, o.points, { method: "bpnet", signal: c2.signal });
  setTimeout(() => c2.abort(), 0);
  await expectCode(p, "ABORTED");
});

test("stages that refine many ICP starts run in slices: progress counts the starts, an abort stops between slices", async () => {
  // icp-multistart: 32 start rotations, 8 per slice → after each of the first three slices an
  // event of the method stage with its count.
  const events = [];
  const r = await reg.register(o.mesh, o.points, { method: "icp-multistart", iterations: 32, refine: "none", onProgress: (e) => events.push(e) });
  assert.ok(isRigid(r.cameraFromModel));
  assert.deepEqual(events, [
    { stage: "prepare", step: 0, steps: 2 },
    { stage: "method", step: 1, steps: 2 },
    { stage: "method", step: 1, steps: 2, done: 8, total: 32 },
    { stage: "method", step: 1, steps: 2, done: 16, total: 32 },
    { stage: "method", step: 1, steps: 2, done: 24, total: 32 },
    { stage: "done", step: 2, steps: 2 },
  ]);
  // An abort after the first slice: the rest of the starts do not run.
  const c = new AbortController();
  const seen = [];
  const aborted = reg.register(o.mesh, o.points, {
    method: "icp-multistart",
    signal: c.signal,
    onProgress: (e) => (seen.push(e.done ?? e.stage), e.done === 8 && c.abort()),
  });
  await expectCode(aborted, "ABORTED");
  assert.deepEqual(seen, ["prepare", "method", 8]);
  // BPNet's icp-flips refinement: every hypothesis × 4 flips, in slices of 8 (verification,
  // 8 hypotheses or fewer, is one slice).
  const flips = [];
  const f = await reg.register(o.mesh, o.points, { method: "bpnet", refine: "icp-flips", onProgress: (e) => flips.push(e) });
  assert.ok(isRigid(f.cameraFromModel));
  const slices = flips.filter((e) => e.done !== undefined);
  assert.ok(slices.every((e) => e.stage === "refine" && e.total % 4 === 0 && e.done % 8 === 0 && e.done < e.total), JSON.stringify(slices));
  assert.deepEqual(slices.map((e) => e.done), slices.map((_, k) => 8 * (k + 1)), "one event per slice, in order");
  assert.equal(slices.length, Math.ceil(slices[0]?.total / 8) - 1 || 0);
});

test("viewpoint: a scene in another frame registers with its camera centre, or as unknown; bad values are named", async () => {
  // The LM-O object's points moved into a "world" frame: 90° about x, then (100, −200, 1500) mm.
  const world = axisAngle([1, 0, 0], 90, [100, -200, 1500]);
  const pts = new Float32Array(o.points.length);
  for (let i = 0; i < pts.length; i += 3) pts.set(apply(world, o.points[i], o.points[i + 1], o.points[i + 2]), i);
  const gt = mul(world, o.gtPose);
  const icp = { initCameraFromModel: mul(world, start), voxelSize: 6, maxCorrespondenceDistance: 20 };
  for (const viewpoint of [[100, -200, 1500], new Float32Array([100, -200, 1500]), "unknown"]) {
    const r = await reg.refinePose(o.mesh, pts, { ...icp, viewpoint });
    const a = add(o.mesh.vertices, r.cameraFromModel, gt);
    assert.ok(a < 0.1 * o.diameter, `viewpoint ${viewpoint}: ADD ${a.toFixed(1)} mm`);
  }
  // "origin" is the default: the same pose as not saying it.
  const plain = await reg.refinePose(o.mesh, o.points, { initCameraFromModel: start, voxelSize: 6, maxCorrespondenceDistance: 20 });
  const origin = await reg.refinePose(o.mesh, o.points, { initCameraFromModel: start, voxelSize: 6, maxCorrespondenceDistance: 20, viewpoint: "origin" });
  assert.deepEqual(Array.from(origin.cameraFromModel), Array.from(plain.cameraFromModel));
  const bad = [
    ["sky", /viewpoint: invalid value: string "sky", expected "origin", "unknown" or an \[x, y, z\] array of finite numbers/],
    [[1, 2], /viewpoint: invalid length 2/],
    [[1, 2, 3, 4, 5], /viewpoint: invalid length 5/],
    [[1, NaN, 3], /viewpoint: .*not a finite number/],
    [[1, 1e39, 3], /viewpoint: \[1\.0, 1e39, 3\.0\] has a coordinate .*beyond f32's range/],
    [7, /viewpoint: invalid type/],
  ];
  for (const [viewpoint, re] of bad) await expectCode(reg.register(o.mesh, o.points, { method: "icp", viewpoint }), "INVALID_INPUT", re);
});

test("bad input throws coded Errors (never a wasm trap) and the registrar keeps working", async () => {
  const pts = o.points;
  const mesh = o.mesh;
  await expectCode(reg.register(new Float32Array(0), pts, { method: "icp" }), "INVALID_INPUT", /model is empty/);
  await expectCode(reg.register(mesh, new Float32Array(0), { method: "icp" }), "INVALID_INPUT", /target is empty/);
  await expectCode(reg.register(mesh, new Float32Array(7), { method: "icp" }), "INVALID_INPUT", /not a multiple of 3/);
  const nan = pts.slice();
  nan[40] = NaN;
  await expectCode(reg.register(mesh, nan, { method: "icp" }), "INVALID_INPUT", /point 13 has a non-finite/);
  await expectCode(reg.register(mesh, pts, { method: "icp", voxelSize: -1 }), "INVALID_INPUT", /voxel/);
  await expectCode(reg.register(mesh, pts, { method: "icp", voxelSize: NaN }), "INVALID_INPUT");
  await expectCode(reg.register(mesh, pts, { method: "icp", voxelsize: 6 }), "INVALID_INPUT", /unknown field `voxelsize`/);
  await expectCode(reg.register(mesh, pts, { method: "icp", seed: -1 }), "INVALID_INPUT", /seed/);
  await expectCode(reg.register(mesh, pts, { method: "sift" }), "UNKNOWN_METHOD", /"sift".*icp, icp-plane/);
  await expectCode(reg.register(mesh, pts, { refine: "fgr" }), "UNKNOWN_METHOD");
  await expectCode(reg.register(mesh, pts, { method: "dcp" }), "METHOD_UNAVAILABLE");
  await expectCode(reg.register(mesh, pts, { method: "prnet" }), "METHOD_UNAVAILABLE", /PRNet head/);
  await expectCode(reg.register(mesh, pts, { method: "idam" }), "METHOD_UNAVAILABLE", /IDAM head/);
  await expectCode(reg.register(mesh, pts, { method: "idam-m" }), "METHOD_UNAVAILABLE", /IDAM head/);
  await expectCode(reg.register(mesh, pts, { draws: 0 }), "INVALID_INPUT", /draws must be 1 to 16/);
  await expectCode(reg.register(mesh, pts, { draws: 17 }), "INVALID_INPUT", /draws/);
  await expectCode(reg.register(mesh, pts, { method: "ransac", ransac: "prosac" }), "INVALID_INPUT", /RANSAC mode "prosac".*lo, open3d/);
  await expectCode(reg.register(mesh, pts, { verify: "best" }), "INVALID_INPUT", /hypothesis verification "best".*first, view, icp/);
  await expectCode(reg.register(mesh, pts, { initCameraFromModel: new Float32Array(15), method: "icp" }), "INVALID_INPUT", /16/);
  const sheared = new Float32Array([2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
  await expectCode(reg.register(mesh, pts, { initCameraFromModel: sheared, method: "icp" }), "INVALID_INPUT");
  await expectCode(reg.register({ points: pts, normals: new Float32Array(3) }, pts, { method: "icp" }), "INVALID_INPUT", /normals/);
  await expectCode(reg.register("mesh", pts), "INVALID_INPUT");
  await expectCode(reg.refinePose(mesh, pts, {}), "INVALID_INPUT", /initCameraFromModel/);
  await expectCode(reg.refinePose(mesh, pts, { initCameraFromModel: start, method: "ransac" }), "UNKNOWN_METHOD");
  await expectCode(reg.loadWeights(new Uint8Array([1, 2, 3])), "WEIGHTS_INVALID");
  await expectCode(Registrar.create({ backend: "cuda" }), "INVALID_INPUT");
  await expectCode(Registrar.create({ weigths: null }), "INVALID_INPUT", /unknown field `weigths`/);
  // WebGPU where there is none: a readable error, or the CPU when asked to fall back.
  await expectCode(Registrar.create({ backend: "webgpu", weights: null }), "BACKEND_UNAVAILABLE", /navigator.gpu/);
  const fb = await Registrar.create({ backend: "webgpu", fallback: "cpu", weights: null });
  assert.equal(fb.backend, "cpu");
  assert.match(fb.fallbackReason, /navigator.gpu/);
  await expectCode(fb.register(mesh, pts, { method: "bpnet" }), "METHOD_UNAVAILABLE", /weights/);
  fb.free();
  await expectCode(fb.register(mesh, pts, { method: "icp" }), "INVALID_INPUT", /freed/);
  // The registrar still works after all of that (weights included).
  assert.equal(reg.weights.model, "bpnet");
  const r = await reg.register(mesh, pts, { method: "icp", initCameraFromModel: start, voxelSize: 6, maxCorrespondenceDistance: 20 });
  assert.ok(add(mesh.vertices, r.cameraFromModel, o.gtPose) < 0.1 * o.diameter);
  assert.ok(ERROR_CODES.includes("ABORTED") && ERROR_CODES.includes("INVALID_INPUT") && ERROR_CODES.includes("UNKNOWN_METHOD"));
});

test("matchProbabilities: the (N + 1) × (M + 1) Sinkhorn map with its bins", async () => {
  const n = 64, m = 48;
  const cloud = (k, phase) => Float32Array.from({ length: 3 * k }, (_, i) => Math.sin(i * 0.37 + phase));
  const p = await reg.matchProbabilities(cloud(n, 0), cloud(m, 1));
  assert.deepEqual([p.rows, p.cols], [n + 1, m + 1]);
  assert.equal(p.values.length, (n + 1) * (m + 1));
  // Real-point entries are probabilities; the bin–bin entry carries the leftover mass.
  assert.ok(p.values.every((v) => Number.isFinite(v) && v >= 0));
  for (let i = 0; i < n; i++) for (let j = 0; j < m; j++) assert.ok(p.values[i * (m + 1) + j] <= 1 + 1e-5);
  await expectCode(reg.matchProbabilities(new Float32Array(3), cloud(m, 1)), "INVALID_INPUT", /3 to 4096/);
});
