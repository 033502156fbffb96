// Native and wasm give the same pose (issue 13, item 6; issue 14's pose record): every method
// on the LM-O frame, registered through the npm package (wasm), matches the pose the native
// release build recorded in tests/golden/lmo_poses.json (scripts/record-lmo-poses): rotation
// entries within 1e-5, translation within 1e-5 of its length — the tolerance of the native
// test tests/lmo_poses.rs. A failure the native build recorded must fail here too.
//
// The comparison needs the same input. The package's BOP helpers build the target as a user
// would (poseFromBop, then visibleMask), and poseFromBop returns the nearest rotation, where
// the native loader renders the visibility mask with BOP's matrix as given, as the BOP toolkit
// does (LM-O object 8's det is 1.0029): a few edge pixels of the masks of objects 6 and 8
// differ. Those two are left out, by name; any other object whose scene differs from the
// native one fails the test.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { Registrar } from "realreg";
import { lmoObject } from "./lmo.mjs";

const ROTATION_TOLERANCE = 1e-5;
const TRANSLATION_TOLERANCE = 1e-5;
// PRNet re-embeds the moved source three times and takes a hard arg-max over its keypoint
// scores each time, so the last-bit differences of wasm's and native's matrix products can
// flip a near-tied match and move the pose by ~1e-4 (object 5: |ΔR| 1.3e-4, |Δt|/|t| 7e-6).
// Its row is held to 1e-3; a different match set or basin would move it by far more. (IDAM's
// rows, one embedding and no re-embedding, agree to 4e-7 and keep the common tolerance.)
const TOLERANCE_OF_METHOD = { prnet: 1e-3 };
/** Objects whose package-built scene differs from the native one (see above). */
const OTHER_INPUT = new Set([6, 8]);
const golden = JSON.parse(readFileSync(new URL("../../tests/golden/lmo_poses.json", import.meta.url), "utf8"));
const objects = new Map();
const object = (id) => objects.get(id) ?? objects.set(id, lmoObject(id)).get(id);
// One registrar per weights file the recording used (BPNet's bundled ones by default; DCP's
// softmax weights, which the package does not bundle, from crate/weights/).
const registrars = new Map();
async function registrar(weights) {
  if (!registrars.has(weights)) {
    const options = weights && weights !== "bpnet-small.rrw" ? { weights: readFileSync(new URL(`../../crate/weights/${weights}`, import.meta.url)) } : {};
    registrars.set(weights, await Registrar.create(options));
  }
  return registrars.get(weights);
}
test.after(() => registrars.forEach((r) => r.free()));

/** cam_R_m2c (row-major 3 × 3) and cam_t_m2c of a column-major 4 × 4. */
function bop(m) {
  return { R: [m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]], t: [m[12], m[13], m[14]] };
}

for (const row of golden.rows) {
  test(`${row.row}: the wasm poses on LM-O equal the native ones`, async () => {
    assert.ok(row.instances.length > 0, "the row records poses");
    const reg = await registrar(row.weights);
    const options = { method: row.method, refine: row.refine ?? "none" };
    const moved = [];
    let compared = 0;
    let worst = { dr: 0, dt: 0 };
    for (const inst of row.instances) {
      const o = object(inst.obj_id);
      const same = o.points.length / 3 === inst.scene_points;
      if (OTHER_INPUT.has(inst.obj_id)) continue;
      assert.ok(same, `object ${inst.obj_id}: ${o.points.length / 3} scene points here, ${inst.scene_points} natively`);
      const r = await reg.register(o.mesh, o.points, options);
      const { R, t } = bop(r.cameraFromModel);
      const dr = Math.max(...R.map((v, k) => Math.abs(v - inst.cam_R_m2c[k])));
      const norm = Math.max(1, Math.hypot(...inst.cam_t_m2c));
      const dt = Math.max(...t.map((v, k) => Math.abs(v - inst.cam_t_m2c[k]))) / norm;
      worst = { dr: Math.max(worst.dr, dr), dt: Math.max(worst.dt, dt) };
      compared++;
      const tol = TOLERANCE_OF_METHOD[row.method];
      if (!(dr <= (tol ?? ROTATION_TOLERANCE) && dt <= (tol ?? TRANSLATION_TOLERANCE)))
        moved.push(`object ${inst.obj_id}: max |ΔR| ${dr.toExponential(2)}, max |Δt|/|t| ${dt.toExponential(2)}`);
    }
    for (const err of row.errors) {
      if (OTHER_INPUT.has(err.obj_id)) continue;
      const o = object(err.obj_id);
      await assert.rejects(reg.register(o.mesh, o.points, options), (e) => e.message.includes(err.error), `object ${err.obj_id} failed natively: ${err.error}`);
    }
    console.log(`${row.row}: ${compared} poses, max |ΔR| ${worst.dr.toExponential(1)}, max |Δt|/|t| ${worst.dt.toExponential(1)}`);
    assert.ok(compared >= row.instances.length - OTHER_INPUT.size, `${row.row}: only ${compared} poses compared`);
    assert.deepEqual(moved, [], `${row.row}: wasm differs from native`);
  });
}
