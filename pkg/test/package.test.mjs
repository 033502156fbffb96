// The packaging test: `npm pack`, install the tarball into a fresh temporary project, import
// it from an ES module there and run one registration on the LM-O frame; then bundle a
// browser app that uses it with Vite (the README's example and config) and check that the
// build ships the package's .wasm, weights and Worker.
import { test, after } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { mkdtempSync, rmSync, writeFileSync, readdirSync, readFileSync, statSync, mkdirSync } from "node:fs";
import os from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { LMO } from "./lmo.mjs";

const pkgDir = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..");

const tmp = mkdtempSync(path.join(os.tmpdir(), "realreg-pack-"));
after(() => rmSync(tmp, { recursive: true, force: true }));
const app = path.join(tmp, "app");

test("npm pack → npm install in a fresh project → import → register", { timeout: 300_000 }, () => {
  const out = execFileSync("npm", ["pack", "--pack-destination", tmp, "--json"], { cwd: pkgDir, encoding: "utf8" });
  const info = JSON.parse(out.slice(out.indexOf("[")))[0];
  const files = info.files.map((f) => f.path);
  for (const f of ["dist/index.js", "dist/index.d.ts", "dist/worker.js", "dist/worker-entry.js", "dist/wasm/cpu/realreg_bg.wasm", "dist/weights/bpnet-small.rrw", "README.md", "package.json"])
    assert.ok(files.includes(f), `tarball lacks ${f}`);
  assert.ok(!files.some((f) => f.startsWith("src/") || f.startsWith("test/") || f.includes("node_modules")), "tarball ships sources or tests");
  const tarball = path.join(tmp, readdirSync(tmp).find((f) => f.endsWith(".tgz")));
  mkdirSync(app, { recursive: true });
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
});

test("Vite bundles a browser app using the installed package: .wasm, weights and Worker ship", { timeout: 300_000 }, () => {
  assert.ok(statSync(path.join(app, "node_modules/realreg/package.json")).isFile(), "the install test ran first");
  // The README's Vite config and (the gist of) its example.
  writeFileSync(path.join(app, "vite.config.js"), `export default { optimizeDeps: { exclude: ["realreg"] } };\n`);
  writeFileSync(path.join(app, "index.html"), `<!doctype html><script type="module" src="/web.js"></script>\n`);
  writeFileSync(
    path.join(app, "web.js"),
    `import { Registrar, loadMesh } from "realreg";
import { RegistrarWorker } from "realreg/worker";
const reg = await Registrar.create({ backend: "auto", fallback: "cpu" });
const model = loadMesh(new Uint8Array(await (await fetch("/obj.ply")).arrayBuffer()), "ply");
const worker = await RegistrarWorker.create({ backend: "webgpu", fallback: "cpu" });
console.log(reg.backend, worker.backend, model.vertices.length);
`,
  );
  const vite = path.join(pkgDir, "node_modules/vite/bin/vite.js");
  execFileSync("node", [vite, "build", "--logLevel", "warn"], { cwd: app, stdio: "pipe" });
  const outDir = path.join(app, "dist");
  const shipped = [];
  const walk = (d) => {
    for (const f of readdirSync(d, { withFileTypes: true })) {
      const p = path.join(d, f.name);
      if (f.isDirectory()) walk(p);
      else shipped.push({ p, name: f.name, size: statSync(p).size });
    }
  };
  walk(outDir);
  const installed = path.join(app, "node_modules/realreg/dist");
  const same = (file) => {
    const size = statSync(path.join(installed, file)).size;
    return shipped.find((f) => f.size === size && readFileSync(f.p).equals(readFileSync(path.join(installed, file))));
  };
  assert.ok(same("wasm/cpu/realreg_bg.wasm"), `the CPU .wasm is not among ${shipped.map((f) => f.name)}`);
  assert.ok(same("weights/bpnet-small.rrw"), `the bundled weights are not among ${shipped.map((f) => f.name)}`);
  let webgpu = false;
  try {
    statSync(path.join(installed, "wasm/webgpu/realreg_bg.wasm"));
    webgpu = true;
  } catch {}
  if (webgpu) assert.ok(same("wasm/webgpu/realreg_bg.wasm"), "the WebGPU .wasm is in the package but not in the app");
  // The Worker: a separate chunk that loads the package's entry (and so the .wasm).
  const js = shipped.filter((f) => f.name.endsWith(".js"));
  assert.ok(js.length >= 2, `expected the app and a Worker chunk, found ${js.map((f) => f.name)}`);
  assert.ok(
    js.some((f) => /worker/i.test(f.name) || readFileSync(f.p, "utf8").includes("onmessage")),
    `no Worker chunk among ${js.map((f) => f.name)}`,
  );
});
