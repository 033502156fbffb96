// Compares the poses of two `realreg eval bop --json` outputs (e.g. out/eval-lmo/ of two
// builds, `scripts/eval-lmo` run before and after a change): per row, the largest entry
// difference of R and t over the instances both have, and the ADD(-S) count and AR of each.
//   node tests/node/compare_poses.mjs OLD_DIR NEW_DIR     (exit 1 when a pose differs)
import { readdirSync, readFileSync, existsSync } from "node:fs";
import path from "node:path";

const [oldDir, newDir] = process.argv.slice(2);
if (!oldDir || !newDir) {
  console.error("usage: node tests/node/compare_poses.mjs OLD_DIR NEW_DIR");
  process.exit(2);
}
let differs = false;
for (const file of readdirSync(newDir).filter((f) => f.endsWith(".json")).sort()) {
  const row = file.replace(/\.json$/, "");
  const b = JSON.parse(readFileSync(path.join(newDir, file), "utf8"));
  if (!existsSync(path.join(oldDir, file))) {
    console.log(`${row.padEnd(18)} only in ${newDir}: ${b.correct}/${b.instances.length}, AR ${b.ar.toFixed(3)}`);
    continue;
  }
  const a = JSON.parse(readFileSync(path.join(oldDir, file), "utf8"));
  const before = new Map(a.instances.map((i) => [`${i.scene_id}/${i.im_id}/${i.obj_id}`, i]));
  let dr = 0, dt = 0, n = 0;
  for (const i of b.instances) {
    const j = before.get(`${i.scene_id}/${i.im_id}/${i.obj_id}`);
    if (!j || !i.cam_R_m2c.length || !j.cam_R_m2c.length) continue;
    n++;
    i.cam_R_m2c.forEach((v, k) => (dr = Math.max(dr, Math.abs(v - j.cam_R_m2c[k]))));
    i.cam_t_m2c.forEach((v, k) => (dt = Math.max(dt, Math.abs(v - j.cam_t_m2c[k]))));
  }
  if (dr > 0 || dt > 0) differs = true;
  console.log(`${row.padEnd(18)} ${n} poses: max |ΔR| ${dr.toExponential(2)}, max |Δt| ${dt.toExponential(2)}; ` +
    `ADD(-S) ${a.correct} → ${b.correct}, AR ${a.ar.toFixed(3)} → ${b.ar.toFixed(3)}`);
}
process.exit(differs ? 1 : 0);
