// The packaging test: `npm pack`, install the tarball into a fresh temporary project, import
// it from an ES module there and run one registration on the LM-O frame.
import { test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { mkdtempSync, rmSync, writeFileSync, readdirSync } from "node:fs";
import os from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { LMO } from "./lmo.mjs";

const pkgDir = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..");

test("npm pack → npm install in a fresh project → import → register", { timeout: 300_000 }, () => {
  const tmp = mkdtempSync(path.join(os.tmpdir(), "realreg-pack-"));
  try {
    const out = execFileSync("npm", ["pack", "--pack-destination", tmp, "--json"], { cwd: pkgDir, encoding: "utf8" });
    const info = JSON.parse(out.slice(out.indexOf("[")))[0];
    const files = info.files.map((f) => f.path);
    for (const f of ["dist/index.js", "dist/index.d.ts", "dist/worker.js", "dist/worker-entry.js", "dist/wasm/cpu/realreg_bg.wasm", "dist/weights/bpnet-small.rrw", "README.md", "package.json"])
      assert.ok(files.includes(f), `tarball lacks ${f}`);
    assert.ok(!files.some((f) => f.startsWith("src/") || f.startsWith("test/") || f.includes("node_modules")), "tarball ships sources or tests");
    const tarball = path.join(tmp, readdirSync(tmp).find((f) => f.endsWith(".tgz")));
    const app = path.join(tmp, "app");
    execFileSync("mkdir", ["-p", app]);
    writeFileSync(path.join(app, "package.json"), JSON.stringify({ name: "app", private: true, type: "module" }));
    execFileSync("npm", ["install", "--no-audit", "--no-fund", "--offline", tarball], { cwd: app, stdio: "pipe" });
    writeFileSync(
      path.join(app, "main.mjs"),
      `import { readFileSync } from "node:fs";
import { Registrar, loadMesh, readDepthPng, depthToPoints, visibleMask, poseFromBop } from "realreg";
import { RegistrarWorker } from "realreg/worker";
const D = ${JSON.stringify(LMO)};
const mesh = loadMesh(readFileSync(D + "/models/obj_000005.ply"), "ply");
const depth = readDepthPng(readFileSync(D + "/test/000002/depth/000003.png"));
const cam = JSON.parse(readFileSync(D + "/test/000002/scene_camera.json", "utf8"))["3"];
const gt = JSON.parse(readFileSync(D + "/test/000002/scene_gt.json", "utf8"))["3"].find((o) => o.obj_id === 5);
const gtPose = poseFromBop(gt.cam_R_m2c, gt.cam_t_m2c);
const mask = visibleMask(mesh, depth, { K: cam.cam_K, cameraFromModel: gtPose });
const scene = depthToPoints(depth, { K: cam.cam_K, depthScale: cam.depth_scale, mask });
const reg = await Registrar.create();
const r = await reg.refinePose(mesh, scene, { initCameraFromModel: gtPose, voxelSize: 6, maxCorrespondenceDistance: 20 });
const w = await RegistrarWorker.create({ weights: null });
const rw = await w.refinePose(mesh, scene.slice(), { initCameraFromModel: gtPose, voxelSize: 6, maxCorrespondenceDistance: 20 });
await w.free();
console.log(JSON.stringify({ t: r.translation, gt: gt.cam_t_m2c, fitness: r.fitness, worker: rw.translation, weights: reg.weights.model }));
`,
    );
    const res = JSON.parse(execFileSync("node", ["main.mjs"], { cwd: app, encoding: "utf8" }).trim().split("\n").pop());
    assert.equal(res.weights, "bpnet");
    assert.ok(res.fitness > 0.2, `fitness ${res.fitness}`);
    const dt = Math.hypot(...res.t.map((v, i) => v - res.gt[i]));
    assert.ok(dt < 10, `translation ${dt} mm from GT`);
    assert.deepEqual(res.worker, res.t);
  } finally {
    rmSync(tmp, { recursive: true, force: true });
  }
});
