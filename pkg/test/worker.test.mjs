// realreg/worker under node (worker_threads): the same API in a Worker, buffers transferred,
// progress in order and abort across the boundary, coded errors, recovery.
import { test } from "node:test";
import assert from "node:assert/strict";
import { RegistrarWorker } from "realreg/worker";
import { lmoObject, perturbed, add, isRigid, expectCode, lmoFile, abortAtStage } from "./lmo.mjs";
import { readFileSync } from "node:fs";

const o = lmoObject(5);
const start = perturbed(o.gtPose);
const w = await RegistrarWorker.create();
// Arrays passed to the worker are transferred (detached here): send copies of the shared ones.
const meshCopy = () => ({ kind: "mesh", vertices: o.mesh.vertices.slice(), triangles: o.mesh.triangles.slice() });
test.after(() => w.free());

test("create: backend and weights across the boundary", async () => {
  assert.equal(w.backend, "cpu");
  const info = await w.weights;
  assert.equal(info.model, "bpnet");
});

test("register in the worker: ICP lands within ADD-0.1d; buffers are transferred", async () => {
  const scene = o.points.slice();
  const init = start.slice();
  const events = [];
  const r = await w.register(meshCopy(), scene, {
    method: "icp",
    refine: "none",
    initCameraFromModel: init,
    voxelSize: 6,
    maxCorrespondenceDistance: 20,
    onProgress: (e) => events.push(e),
  });
  // Transferred, not copied: the arrays are detached in this thread.
  assert.equal(scene.byteLength, 0);
  assert.equal(init.byteLength, 0);
  assert.ok(r.cameraFromModel instanceof Float32Array && isRigid(r.cameraFromModel));
  assert.ok(add(o.mesh.vertices, r.cameraFromModel, o.gtPose) < 0.1 * o.diameter);
  assert.deepEqual(events.map((e) => e.stage), ["register", "done"]);
});

test("meshes loaded in the worker stay there; BPNet progress arrives in order", async () => {
  const mesh = await w.loadMesh(readFileSync(lmoFile("models/obj_000005.ply")), "ply");
  assert.equal(mesh.kind, "worker-mesh");
  assert.equal(mesh.vertexCount, o.mesh.vertices.length / 3);
  const events = [];
  try {
    const r = await w.register(mesh, o.points.slice(), { method: "bpnet", onProgress: (e) => events.push(e) });
    assert.ok(isRigid(r.cameraFromModel));
    assert.deepEqual(events.map((e) => `${e.step}:${e.stage}`), ["0:prepare", "1:network", "2:verify", "3:refine", "4:done"]);
  } catch (e) {
    assert.equal(e.code, "REGISTRATION_FAILED", e.message); // random stand-in weights
  }
  // The same handle again (the sample is cached in the worker).
  const r2 = await w.refinePose(mesh, o.points.slice(), { initCameraFromModel: start.slice(), voxelSize: 6, maxCorrespondenceDistance: 20 });
  assert.ok(add(o.mesh.vertices, r2.cameraFromModel, o.gtPose) < 0.1 * o.diameter);
  await w.releaseMesh(mesh);
  await expectCode(w.register(mesh, o.points.slice(), { method: "icp" }), "INVALID_INPUT", /released/);
});

test("abort crosses the boundary: the worker stops between stages with an AbortError", async () => {
  const bpnet = (opts) => w.register(meshCopy(), o.points.slice(), { method: "bpnet", ...opts });
  const { error: err, seen } = await abortAtStage(bpnet, "prepare");
  assert.equal(err.name, "AbortError");
  // The abort message reaches the worker while it prepares; the network stage never ends.
  assert.ok(!seen.includes("refine") && !seen.includes("done"), `stages seen: ${seen}`);
  const pre = new AbortController();
  pre.abort();
  await expectCode(w.register(meshCopy(), o.points.slice(), { method: "icp", signal: pre.signal }), "ABORTED");
});

test("coded errors survive the boundary; the worker keeps working", async () => {
  await expectCode(w.register(meshCopy(), new Float32Array(5), { method: "icp" }), "INVALID_INPUT", /multiple of 3/);
  await expectCode(w.register(meshCopy(), o.points.slice(), { method: "nope" }), "UNKNOWN_METHOD");
  await expectCode(w.register(meshCopy(), o.points.slice(), { method: "icp", bogus: 1 }), "INVALID_INPUT", /unknown field `bogus`/);
  await expectCode(w.loadWeights(new Uint8Array(16)), "WEIGHTS_INVALID");
  const depth = await w.readDepthPng(readFileSync(lmoFile("test/000002/depth/000003.png")));
  assert.deepEqual([depth.width, depth.height], [640, 480]);
  await expectCode(w.depthToPoints(depth.data.slice(0, 100), { width: 640, height: 480, K: o.K }), "INVALID_INPUT", /640×480/);
  // A detached buffer cannot be sent: a coded error, not a DataCloneError.
  const gone = new Float32Array(9);
  structuredClone(gone.buffer, { transfer: [gone.buffer] });
  await expectCode(w.register(meshCopy(), gone, { method: "icp" }), "INVALID_INPUT");
  const pts = await w.depthToPoints(depth, { K: o.K, mask: o.mask.slice() });
  assert.equal(pts.length, o.points.length);
  const r = await w.register(meshCopy(), pts, { method: "icp", initCameraFromModel: start.slice(), voxelSize: 6, maxCorrespondenceDistance: 20 });
  assert.ok(add(o.mesh.vertices, r.cameraFromModel, o.gtPose) < 0.1 * o.diameter);
});

test("a freed worker answers WORKER_FAILED", async () => {
  const w2 = await RegistrarWorker.create({ weights: null });
  await w2.free();
  await expectCode(w2.register(o.mesh, o.points.slice(), { method: "icp" }), "WORKER_FAILED");
});
