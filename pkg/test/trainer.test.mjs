// Fine-tuning through the built package: synthetic pairs rendered from the LM-O mesh, a few
// small optimiser steps on the CPU, the new weights returned and used; progress and abort.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { Registrar, loadMesh } from "realreg";
import { lmoFile, expectCode } from "./lmo.mjs";

const mesh = loadMesh(readFileSync(lmoFile("models/obj_000005.ply")), "ply");
// Small pairs keep the test quick; the defaults are the reference sizes (1024 / 768).
const small = { numSource: 128, numTarget: 96, surfaceSamples: 1024, batch: 1 };

test("trainer: steps in order, returns loadable weights and uses them", async () => {
  const reg = await Registrar.create();
  const before = reg.weights;
  const events = [];
  const out = await reg.trainer({ mesh, iters: 2, ...small, seed: 3, onProgress: (e) => events.push(e) });
  assert.deepEqual(events.map((e) => e.iteration), [1, 2]);
  assert.ok(events.every((e) => e.iters === 2 && Number.isFinite(e.loss) && e.loss > 0));
  assert.deepEqual(out.losses, events.map((e) => e.loss).map(Math.fround));
  assert.ok(out.weights instanceof Uint8Array && out.weights.length > 1000);
  assert.equal(out.weightsInfo.notes.fine_tuned, true);
  assert.equal(out.weightsInfo.notes.iterations, 2);
  assert.notEqual(out.weightsInfo.crc32, before.crc32);
  assert.deepEqual(reg.weights, out.weightsInfo);
  // The bytes load into another registrar.
  const other = await Registrar.create({ weights: out.weights });
  assert.equal(other.weights.crc32, out.weightsInfo.crc32);
  other.free();
  reg.free();
});

test("trainer: a registrar without weights refuses to fine-tune unless told to start from scratch", async () => {
  const none = await Registrar.create({ weights: null });
  await expectCode(none.trainer({ mesh, iters: 1, ...small }), "INVALID_INPUT", /no weights to fine-tune \(it was created with weights: null\).*fromScratch: true/);
  assert.equal(none.weights, null, "the refusal loads nothing");
  const fresh = await none.trainer({ mesh, iters: 1, ...small, fromScratch: true });
  assert.ok(fresh.weights instanceof Uint8Array && fresh.weights.length > 1000);
  assert.equal(none.weights?.model, "bpnet", "the new network is used from then on");
  none.free();
});

test("trainer: abort between steps; bad options; keeps working", async () => {
  const reg = await Registrar.create();
  const crc = reg.weights.crc32;
  const c = new AbortController();
  const seen = [];
  await expectCode(
    reg.trainer({ mesh, iters: 5, ...small, signal: c.signal, onProgress: (e) => (seen.push(e.iteration), c.abort()) }),
    "ABORTED",
  );
  assert.deepEqual(seen, [1]);
  assert.equal(reg.weights.crc32, crc, "an aborted fine-tuning leaves the weights alone");
  await expectCode(reg.trainer({ mesh, iters: 0 }), "INVALID_INPUT");
  await expectCode(reg.trainer({ mesh, iters: 1, lr: 0.1 }), "INVALID_INPUT", /unknown field `lr`/);
  await expectCode(reg.trainer({ mesh: new Float32Array(9), iters: 1 }), "INVALID_INPUT", /mesh/);
  await expectCode(reg.trainer({ mesh: { kind: "mesh", vertices: mesh.vertices, triangles: new Uint32Array(0) }, iters: 1 }), "INVALID_INPUT", /triangles/);
  const out = await reg.trainer({ mesh, iters: 1, ...small });
  assert.equal(out.losses.length, 1);
  reg.free();
});
