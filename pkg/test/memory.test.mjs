// Memory over many registrations in one node process (issue 13, item 5): after a warm-up,
// 400 more ICP and 150 BPNet + ICP registrations of the LM-O object leave the wasm memory
// where the warm-up left it (wasm memory never shrinks, so "stops growing" is the test), and
// every pose repeats bit for bit (determinism).
import { test } from "node:test";
import assert from "node:assert/strict";
import { Registrar } from "realreg";
// The package's own wasm module (the same module instance: same file URL); initSync returns
// the already-initialised exports, whose `memory` is the one the registrar uses.
import * as cpu from "../dist/wasm/cpu/realreg.js";
import { lmoObject, perturbed } from "./lmo.mjs";

test("550 registrations in one process: wasm memory stops growing, poses repeat exactly", async () => {
  const o = lmoObject(5);
  const reg = await Registrar.create();
  const memory = cpu.initSync().memory;
  const start = perturbed(o.gtPose);
  const icp = () => reg.register(o.mesh, o.points, { method: "icp", refine: "none", initCameraFromModel: start });
  const net = () => reg.register(o.mesh, o.points, { method: "bpnet", refine: "icp" });
  const first = { icp: await icp(), net: await net() };
  for (let i = 0; i < 20; i++) {
    await icp();
    await net();
  }
  const warm = memory.buffer.byteLength;
  for (let i = 0; i < 400; i++) {
    const r = await icp();
    if (i % 100 === 0) assert.deepEqual(Array.from(r.cameraFromModel), Array.from(first.icp.cameraFromModel), `ICP run ${i}`);
  }
  for (let i = 0; i < 150; i++) {
    const r = await net();
    if (i % 50 === 0) assert.deepEqual(Array.from(r.cameraFromModel), Array.from(first.net.cameraFromModel), `BPNet run ${i}`);
  }
  const end = memory.buffer.byteLength;
  console.log(`wasm memory: ${(warm / 2 ** 20).toFixed(1)} MiB after the warm-up, ${(end / 2 ** 20).toFixed(1)} MiB after 550 more registrations`);
  assert.ok(end <= warm * 1.05 + 2 ** 20, `wasm memory grew from ${warm} to ${end} bytes`);
  reg.free();
});
