// ICP in node, side by side: realreg's npm package (wasm, CPU) vs pcl.js 1.16 (PCL in wasm), on
// the clouds bench/classical prepared for case (ii) (LM-O object 5: model samples and the masked
// depth points, both voxelised at 0.03 × diameter, origin-anchored) from the same start pose,
// 30 iterations at most, the same correspondence distance. pcl.js's align() takes no initial
// guess, so its source is moved by the start pose first (outside the timing).
//   node bench/node/icp.mjs OUT_DIR REPEAT     (OUT_DIR: bench/out, after bench/classical)
import { readFileSync } from "node:fs";
import { performance } from "node:perf_hooks";
import { createRequire } from "node:module";
import { Registrar } from "../../pkg/dist/index.js";

const [out = "bench/out", repeat = "15"] = process.argv.slice(2);
const reps = Number(repeat);
const require = createRequire(import.meta.url);
const PCL = require("pcl.js");

/** xyz of a binary little-endian PLY with double x, y, z (+ normals) as Open3D writes it. */
function readPly(path) {
  const buf = readFileSync(path);
  const end = buf.indexOf("end_header\n") + "end_header\n".length;
  const header = buf.subarray(0, end).toString("latin1");
  const n = Number(/element vertex (\d+)/.exec(header)[1]);
  const props = header.split("\n").filter((l) => l.startsWith("property double")).length;
  const view = new DataView(buf.buffer, buf.byteOffset + end);
  const xyz = new Float32Array(3 * n);
  for (let i = 0; i < n; i++) for (let k = 0; k < 3; k++) xyz[3 * i + k] = view.getFloat64(8 * (props * i + k), true);
  return xyz;
}
const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];
const src = readPly(`${out}/ii/obj5.src.ply`);
const tgt = readPly(`${out}/ii/obj5.tgt.ply`);
const init = JSON.parse(readFileSync(`${out}/cases/lmo5_init.json`, "utf8"));
const cmd = readFileSync(`${out}/ii/obj5.icp.cmd`, "utf8");
const voxel = Number(/--voxel (\S+)/.exec(cmd)[1]);
const maxCorr = Number(/--max-corr (\S+)/.exec(cmd)[1]);
const R = init.cam_R_m2c, t = init.cam_t_m2c;
// Column-major 4 × 4 of the start pose.
const start = new Float32Array([R[0], R[3], R[6], 0, R[1], R[4], R[7], 0, R[2], R[5], R[8], 0, t[0], t[1], t[2], 1]);

const reg = await Registrar.create({ weights: null });
const ours = [];
let ourPose;
for (let i = 0; i <= reps; i++) {
  const r = await reg.refinePose({ points: src }, tgt, { initCameraFromModel: start, method: "icp", voxelSize: voxel, maxCorrespondenceDistance: maxCorr, iterations: 30 });
  if (i > 0) ours.push(r.timingsMs.method);
  ourPose = r.cameraFromModel;
}
reg.free();

await PCL.init();
const cloudOf = (xyz, pose) => {
  const c = new PCL.PointCloud(PCL.PointXYZ);
  for (let i = 0; i < xyz.length / 3; i++) {
    let [x, y, z] = [xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]];
    if (pose) [x, y, z] = [R[0] * x + R[1] * y + R[2] * z + t[0], R[3] * x + R[4] * y + R[5] * z + t[1], R[6] * x + R[7] * y + R[8] * z + t[2]];
    c.addPoint(new PCL.PointXYZ(x, y, z));
  }
  return c;
};
const moved = cloudOf(src, true);
const target = cloudOf(tgt, false);
const theirs = [];
let converged;
for (let i = 0; i <= reps; i++) {
  const icp = new PCL.IterativeClosestPoint();
  icp.setInputSource(moved);
  icp.setInputTarget(target);
  icp.setMaximumIterations(30);
  icp.setMaxCorrespondenceDistance(maxCorr);
  const output = new PCL.PointCloud(PCL.PointXYZ);
  const t0 = performance.now();
  icp.align(output);
  const ms = performance.now() - t0;
  if (i > 0) theirs.push(ms);
  converged = icp.hasConverged();
}
const [a, b] = [median(ours), median(theirs)];
console.log(JSON.stringify({
  points: [src.length / 3, tgt.length / 3], voxel, max_corr: maxCorr, repeat: reps, node: process.version,
  realreg_ms: +a.toFixed(2), pcljs_ms: +b.toFixed(2), ratio: +(a / b).toFixed(2), pcljs_converged: converged,
  realreg_t: Array.from(ourPose.slice(12, 15)).map((v) => +v.toFixed(2)),
}));
