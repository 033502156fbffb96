// Times one LM-O registration (object 5, scene 2, image 3) through the built package in node
// (CPU backend) and through the native CLI on the same input, and prints the ratio.
//   node pkg/bench/register-vs-native.mjs [METHOD] [REPEAT]     (defaults: icp, 20)
// Same input on both sides: the model is the CLI's 50 000-sample surface cloud (seed 0), the
// scene the BOP visible mask (δ = 15 mm) back-projected; ICP starts 5° / 10 mm off GT, voxel
// 6 mm, correspondences 20 mm. Native runs with RAYON_NUM_THREADS=1 (wasm is one thread).
// The native time is the CLI's own `time_ms` (median register call); the node time is the
// median wall time of `reg.register(...)` on the pre-sampled cloud (facade + wasm).
import { execFileSync } from "node:child_process";
import { mkdtempSync, writeFileSync } from "node:fs";
import os from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { Registrar, sampleSurface, poseToBop } from "realreg";
import { lmoObject, perturbed, LMO } from "../test/lmo.mjs";

const [method = "icp", repeat = "20"] = process.argv.slice(2);
const n = Number(repeat);
const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");
const cli = process.env.REALREG_CLI ?? path.join(root, "target/release/realreg");

const o = lmoObject(5);
const start = perturbed(o.gtPose);
const model = sampleSurface(o.mesh, 50_000, 0);
const opts = method === "bpnet" ? { method, refine: "icp" } : { method, refine: "none", initCameraFromModel: start, voxelSize: 6, maxCorrespondenceDistance: 20 };

const reg = await Registrar.create();
const times = [];
let r;
for (let i = 0; i < n + 2; i++) {
  const t0 = performance.now();
  r = await reg.register(model, o.points, opts);
  if (i >= 2) times.push(performance.now() - t0); // two warm-up runs
}
times.sort((a, b) => a - b);
const nodeMs = times[Math.floor(times.length / 2)];

const dir = mkdtempSync(path.join(os.tmpdir(), "realreg-bench-"));
const init = path.join(dir, "init.json");
const bop = poseToBop(start);
writeFileSync(init, JSON.stringify({ cam_R_m2c: bop.rotation, cam_t_m2c: bop.translation }));
const args = ["register", "--model", path.join(LMO, "models/obj_000005.ply"), "--bop", LMO, "--scene", "2", "--im", "3", "--obj", "5", "--method", method, "--repeat", String(n), "--json"];
if (method === "bpnet") args.push("--refine", "icp", "--weights", path.join(root, "pkg/dist/weights/bpnet-small.rrw"));
else args.push("--init", init, "--voxel", "6", "--max-corr", "20");
const native = JSON.parse(execFileSync(cli, args, { encoding: "utf8", env: { ...process.env, RAYON_NUM_THREADS: "1" } }));

console.log(JSON.stringify({
  method,
  repeat: n,
  node_ms: +nodeMs.toFixed(2),
  node_stage_ms: r.timingsMs,
  native_ms: +native.time_ms.toFixed(2),
  ratio: +(nodeMs / native.time_ms).toFixed(2),
  same_input: { model_points: [r.modelPoints, native.model_points], target_points: [r.targetPoints, native.target_points] },
  translation: { node: r.translation.map((v) => +v.toFixed(3)), native: native.cam_t_m2c.map((v) => +v.toFixed(3)) },
  load: os.loadavg()[0].toFixed(2),
}));
