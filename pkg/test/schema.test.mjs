// One schema for the boundary: the TypeScript declarations (src/types.ts, src/errors.ts, and
// the core's own block in crate/src/web/types.rs) must name exactly what the Rust core accepts. The core describes itself
// (`boundarySchema()`, built from its own types: the serde field names of each options struct,
// the error-code enum, the method and refinement names); this test fails when a key, a code or
// a name is added or renamed on one side only.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { init, limits } from "../dist/index.js";

const src = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../src");
const types = readFileSync(path.join(src, "types.ts"), "utf8");
const errors = readFileSync(path.join(src, "errors.ts"), "utf8");

/** The property names of `export interface NAME … { … }` in `text` (comments dropped). */
function interfaceKeys(name, text = types, file = "types.ts") {
  const start = text.indexOf(`export interface ${name} `);
  assert.ok(start >= 0, `${file} declares no interface ${name}`);
  let i = text.indexOf("{", start) + 1;
  let depth = 1;
  let body = "";
  for (; depth > 0; i++) {
    const c = text[i];
    if (c === "{") depth++;
    if (c === "}") depth--;
    if (depth > 0) body += c;
  }
  body = body.replace(/\/\*[\s\S]*?\*\//g, "").replace(/\/\/.*$/gm, "");
  return [...body.matchAll(/^\s*(?:readonly\s+)?([A-Za-z_][A-Za-z0-9_]*)\??\s*:/gm)].map((m) => m[1]);
}

/** The string literals of `export type NAME = "a" | "b" …;`. */
function unionLiterals(text, name) {
  const m = text.match(new RegExp(`export type ${name} =([^;]*);`));
  assert.ok(m, `no type ${name}`);
  return [...m[1].matchAll(/"([^"]+)"/g)].map((x) => x[1]);
}

const sorted = (xs) => [...new Set(xs)].sort();

test("types.ts and errors.ts declare exactly what the core accepts", async () => {
  const raw = await init();
  const schema = raw.boundarySchema();

  // Keys the facade handles itself before the options reach the core.
  const facadeOnly = {
    RegisterOptions: ["initCameraFromModel", "modelSamples", "onProgress", "signal"],
    TrainerOptions: ["mesh", "onProgress", "signal"],
    DepthToPointsOptions: ["mask"],
    VisibleMaskOptions: ["cameraFromModel"],
  };
  const pairs = [
    ["RegisterOptions", "register"],
    ["TrainerOptions", "train"],
    ["DepthToPointsOptions", "depthToPoints"],
    ["VisibleMaskOptions", "visibleMask"],
  ];
  for (const [ts, rust] of pairs) {
    const declared = interfaceKeys(ts).filter((k) => !facadeOnly[ts].includes(k));
    assert.deepEqual(sorted(declared), sorted(schema.options[rust]), `${ts} (types.ts) vs the core's ${rust} options`);
  }

  // The core's own TypeScript block (web/types.rs, emitted into the wasm-bindgen .d.ts).
  const rawDts = readFileSync(path.join(src, "../dist/wasm/cpu/realreg.d.ts"), "utf8");
  for (const [ts, rust] of [
    ["RawRegisterOptions", "register"],
    ["RawTrainOptions", "train"],
    ["RawDepthOptions", "depthToPoints"],
    ["RawVisibleMaskOptions", "visibleMask"],
  ]) {
    assert.deepEqual(sorted(interfaceKeys(ts, rawDts, "realreg.d.ts")), sorted(schema.options[rust]), `${ts} (web/types.rs) vs the core's ${rust} options`);
  }

  assert.deepEqual(sorted(unionLiterals(types, "MethodName")), sorted(schema.methods), "MethodName vs the core's methods");
  const refine = types.match(/refine\?:([^;]*);/);
  const refinements = [...refine[1].matchAll(/"([^"]+)"/g)].map((x) => x[1]).filter((r) => r !== "none");
  assert.deepEqual(sorted(refinements), sorted(schema.refinements), "RegisterOptions.refine vs the core's refinements");

  // Every code the core throws is declared; the rest are the facade's own.
  const jsOnly = ["ABORTED", "NOT_INITIALISED", "WORKER_FAILED"];
  const declaredCodes = unionLiterals(errors, "ErrorCode");
  assert.deepEqual(sorted(declaredCodes.filter((c) => !jsOnly.includes(c))), sorted(schema.errorCodes), "ErrorCode vs the core's codes");

  // The facade's defaults are the core's.
  assert.deepEqual(limits(), schema.limits);
  assert.equal(schema.limits.modelSamples, 50_000);
  assert.equal(schema.limits.maxNetPoints, 4096);
  assert.equal(schema.limits.maxSurfaceSamples, 5_000_000);
  assert.ok(types.includes(`threshold (${schema.limits.lowConfidence})`), "types.ts documents the low-confidence threshold");
});
