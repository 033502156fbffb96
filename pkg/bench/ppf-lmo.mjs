// PPF on every object of the LM-O frame (scene 2, image 3) through the built package in node
// (CPU backend, one thread): the first registration of each mesh (model table built) and a
// second one (table reused), and ADD(-S) against 0.1 × the diameter. The native figures
// come from `realreg bench ppf` (BENCHMARKS.md).
//   node pkg/bench/ppf-lmo.mjs
import { readFileSync } from "node:fs";
import { Registrar } from "realreg";
import { lmoObject, lmoFile, add } from "../test/lmo.mjs";

const reg = await Registrar.create();
const info = JSON.parse(readFileSync(lmoFile("models/models_info.json"), "utf8"));
console.log("| obj | first ms (table + match) | second ms (cached table) | ADD mm | 0.1 d | ok |");
console.log("|---|---|---|---|---|---|");
let ok = 0;
const times = [];
for (const obj of [1, 5, 6, 8, 9, 10, 11, 12]) {
  const o = lmoObject(obj);
  const t0 = performance.now();
  const r = await reg.register(o.mesh, o.points, { method: "ppf", refine: "none" });
  const first = performance.now() - t0;
  const t1 = performance.now();
  await reg.register(o.mesh, o.points, { method: "ppf", refine: "none" });
  const second = performance.now() - t1;
  // ADD for the asymmetric objects; the symmetric ones (10, 11) are reported by ADD too here
  // (the native table has ADD-S).
  const a = add(o.mesh.vertices, r.cameraFromModel, o.gtPose);
  const sym = Boolean(info[String(obj)].symmetries_discrete || info[String(obj)].symmetries_continuous);
  const good = a < 0.1 * o.diameter;
  ok += good;
  times.push([first, second]);
  console.log(`| ${obj}${sym ? " (S)" : ""} | ${first.toFixed(0)} | ${second.toFixed(0)} | ${a.toFixed(1)} | ${(0.1 * o.diameter).toFixed(1)} | ${good ? "✓" : "✗"} |`);
}
const mean = (k) => times.reduce((s, t) => s + t[k], 0) / times.length;
console.log(`mean: first ${mean(0).toFixed(0)} ms, second ${mean(1).toFixed(0)} ms; ${ok}/8 within ADD-0.1d (plain ADD)`);
reg.free?.();
