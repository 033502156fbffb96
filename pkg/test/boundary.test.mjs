// The JS boundary under seeded random bad input (issue 13, item 4): 1,000 calls of the npm
// API with wrong types, lengths, NaN, unknown or out-of-range options, truncated files,
// aborted signals and freed objects. Each must throw (or reject with) an Error whose `code`
// is one of ERROR_CODES — never a wasm trap (RuntimeError) or a plain TypeError — and the
// registrar must still register the LM-O object correctly afterwards.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import {
  Registrar, ERROR_CODES, loadMesh, loadCloud, readDepthPng, readMaskPng, depthToPoints,
  sampleSurface, visibleMask, poseFromBop,
} from "realreg";
import { lmoObject, lmoFile, add } from "./lmo.mjs";

/** Mulberry32: a small seeded generator. */
function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

test("1,000 seeded random bad inputs: coded Errors only, and the registrar still works", async () => {
  const r = rng(13);
  const pick = (xs) => xs[Math.floor(r() * xs.length)];
  const o = lmoObject(5);
  const ply = readFileSync(lmoFile("models/obj_000005.ply"));
  const png = readFileSync(lmoFile("test/000002/depth/000003.png"));
  const reg = await Registrar.create();
  const weightsBefore = reg.weights;
  assert.ok(weightsBefore, "the bundled weights load by default");
  const freed = await Registrar.create();
  freed.free();
  const junkValues = [undefined, null, 0, -1, NaN, Infinity, "x", {}, [], [1, 2], true, () => 1, Symbol("s"), 2 ** 40, new Float64Array(5)];
  const badFloats = () => {
    const n = pick([0, 1, 2, 4, 7, 9, 30]);
    const a = new Float32Array(n);
    for (let i = 0; i < n; i++) a[i] = pick([NaN, Infinity, -Infinity, 1e38, 0, r() * 10]);
    return a;
  };
  const truncated = (b) => b.subarray(0, Math.floor(r() * Math.min(b.length, 4000)));
  const flipped = (b) => {
    const c = Uint8Array.from(b.subarray(0, Math.min(b.length, 20000)));
    for (let k = 0; k < 20; k++) c[Math.floor(r() * c.length)] ^= 1 << Math.floor(r() * 8);
    return c;
  };
  const aborted = () => {
    const c = new AbortController();
    c.abort();
    return c.signal;
  };
  const calls = [
    () => loadMesh(pick([truncated(ply), flipped(ply), pick(junkValues)]), pick(["ply", "off", "obj", "stl", "glb", pick(junkValues)])),
    () => loadCloud(pick([truncated(ply), flipped(ply), pick(junkValues)]), pick(["ply", "pcd", "xyz"])),
    () => readDepthPng(pick([truncated(png), flipped(png), pick(junkValues)])),
    () => readMaskPng(pick([truncated(png), flipped(png), pick(junkValues)])),
    () => depthToPoints(pick([{ width: 3, height: 3, data: new Uint16Array(2) }, pick(junkValues)]), { K: pick([[1, 2, 3], [0, 0, 0, 0, 0, 0, 0, 0, 1], pick(junkValues)]), depthScale: pick([0, -1, NaN, pick(junkValues)]) }),
    () => sampleSurface(pick([o.mesh, pick(junkValues)]), pick([-1, 0, NaN, 1e12, pick(junkValues)])),
    () => visibleMask(o.mesh, pick([o.depth, pick(junkValues)]), { K: o.K, depthScale: o.depthScale, cameraFromModel: pick([badFloats(), pick(junkValues)]), delta: pick([-1, NaN, 15]) }),
    () => poseFromBop(pick([badFloats(), [1.2, 0, 0, 0, 1, 0, 0, 0, 1], pick(junkValues)]), pick([[0, 0], pick(junkValues)])),
    () => reg.register(pick([o.mesh, badFloats(), pick(junkValues)]), pick([o.points, badFloats(), pick(junkValues)]), { method: pick(["sift", "ICP", "bpnet", 3, null]), iterations: pick([-1, 0.5, 1e9, "10"]) }),
    () => reg.register(o.mesh, pick([badFloats(), new Float32Array(6)]), { method: pick(["icp", "ppf", "ransac", "teaser", "fgr"]), refine: "icp" }),
    () => reg.register(o.mesh, o.points, { method: "icp", [pick(["voxel", "iters", "methd", "refinement"])]: 1 }),
    () => reg.register(o.mesh, o.points, { method: "icp", voxelSize: pick([0, -1, NaN, Infinity, "6"]) }),
    () => reg.register(o.mesh, o.points, { method: "icp", maxCorrespondenceDistance: pick([0, -5, NaN]) }),
    () => reg.register(o.mesh, o.points, { method: pick(["icp", "bpnet", "ppf"]), signal: aborted() }),
    () => reg.register(o.mesh, o.points, { method: "bpnet", numSource: pick([0, 5000, -3, 1.5]) }),
    () => reg.refinePose(o.mesh, o.points, { initCameraFromModel: pick([badFloats(), new Float32Array(16), pick(junkValues)]) }),
    () => freed.register(o.mesh, o.points, { method: "icp" }),
    () => reg.loadWeights(pick([truncated(ply), new Uint8Array(0), flipped(png), pick(junkValues)])),
  ];
  const codes = new Map();
  let threw = 0;
  for (let k = 0; k < 1000; k++) {
    const call = pick(calls);
    let err = null;
    try {
      await call();
    } catch (e) {
      err = e;
    }
    if (err === null) continue; // some random inputs are valid (e.g. a truncated file that parses)
    threw++;
    assert.ok(err instanceof Error, `call ${k}: threw a non-Error ${String(err)}`);
    assert.ok(ERROR_CODES.includes(err.code), `call ${k}: ${err.name} without a known code: ${err.message}`);
    assert.notEqual(err.name, "RuntimeError", `call ${k}: a wasm trap: ${err.message}`);
    codes.set(err.code, (codes.get(err.code) ?? 0) + 1);
  }
  console.log(`${threw} of 1,000 calls threw; codes: ${JSON.stringify(Object.fromEntries(codes))}`);
  assert.ok(threw > 700, `${threw} errors: the generator should mostly make bad input`);
  // Nothing was lost: the bundled weights are still loaded (failed loads keep them), and the
  // registrar still registers — with the network and with PPF.
  assert.deepEqual(reg.weights, weightsBefore, "a failed loadWeights must keep the loaded weights");
  for (const method of ["ppf", "bpnet"]) {
    const ok = await reg.register(o.mesh, o.points, { method, refine: "icp" });
    const a = add(o.mesh.vertices, ok.cameraFromModel, o.gtPose);
    assert.ok(a < 0.1 * o.diameter, `${method} after the bad inputs: ADD ${a}`);
  }
});

test("300 seeded random bad registrations through realreg/worker: coded Errors, the worker keeps working", async () => {
  const { RegistrarWorker } = await import("realreg/worker");
  const r = rng(31);
  const pick = (xs) => xs[Math.floor(r() * xs.length)];
  const o = lmoObject(5);
  const w = await RegistrarWorker.create();
  try {
    const mesh = () => ({ kind: "mesh", vertices: o.mesh.vertices.slice(), triangles: o.mesh.triangles.slice() });
    const junk = [undefined, null, 0, NaN, "x", {}, [], [1, 2], true, new Float32Array(5), new Float32Array([NaN, 1, 2])];
    const aborted = () => {
      const c = new AbortController();
      c.abort();
      return c.signal;
    };
    const calls = [
      () => w.register(pick([mesh(), pick(junk)]), pick([o.points.slice(), pick(junk)]), { method: pick(["sift", 7, null, "icp"]), voxelSize: pick([0, -1, NaN]) }),
      () => w.register(mesh(), o.points.slice(), { method: "icp", [pick(["voxel", "methd", "iters"])]: 1 }),
      () => w.register(mesh(), o.points.slice(), { method: pick(["icp", "ppf", "bpnet"]), signal: aborted() }),
      () => w.refinePose(mesh(), o.points.slice(), { initCameraFromModel: pick([new Float32Array(16), new Float32Array(3), pick(junk)]) }),
      () => w.register(mesh(), pick([new Float32Array(6), new Float32Array(0)]), { method: pick(["icp", "ppf", "ransac"]) }),
    ];
    const codes = new Map();
    let threw = 0;
    for (let k = 0; k < 300; k++) {
      let err = null;
      try {
        await pick(calls)();
      } catch (e) {
        err = e;
      }
      if (err === null) continue;
      threw++;
      assert.ok(err instanceof Error, `call ${k}: a non-Error ${String(err)}`);
      assert.ok(ERROR_CODES.includes(err.code), `call ${k}: ${err.name} without a known code: ${err.message}`);
      codes.set(err.code, (codes.get(err.code) ?? 0) + 1);
    }
    console.log(`worker: ${threw} of 300 calls threw; codes: ${JSON.stringify(Object.fromEntries(codes))}`);
    assert.ok(threw > 200, `${threw} errors`);
    const ok = await w.register(mesh(), o.points.slice(), { method: "ppf", refine: "icp" });
    assert.ok(add(o.mesh.vertices, ok.cameraFromModel, o.gtPose) < 0.1 * o.diameter, "the worker registers after the bad calls");
  } finally {
    w.free();
  }
});
