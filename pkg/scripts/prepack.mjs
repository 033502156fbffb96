// npm's prepack: checks that pkg/dist holds what the tarball ships. The TypeScript facade is
// compiled here when missing or older than its sources; the wasm artifacts and the weights
// come from `bash scripts/build-pkg` (cargo + wasm-bindgen, minutes), which this script
// names and does not run.
import { existsSync, readdirSync, statSync } from "node:fs";
import { execFileSync } from "node:child_process";
import path from "node:path";
import { fileURLToPath } from "node:url";

const pkg = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..");
const dist = path.join(pkg, "dist");
const need = ["wasm/cpu/realreg.js", "wasm/cpu/realreg_bg.wasm", "weights/bpnet-small.rrw"];
const missing = need.filter((f) => !existsSync(path.join(dist, f)));
if (missing.length) {
  console.error(`prepack: pkg/dist lacks ${missing.join(", ")}.\n  Build it first, from the repository root: bash scripts/build-pkg   (add --cpu to skip the WebGPU artifact)`);
  process.exit(1);
}
const srcDir = path.join(pkg, "src");
const newest = Math.max(...readdirSync(srcDir).map((f) => statSync(path.join(srcDir, f)).mtimeMs));
const outs = readdirSync(srcDir)
  .filter((f) => f.endsWith(".ts"))
  .map((f) => path.join(dist, f.replace(/\.ts$/, ".js")));
if (outs.some((f) => !existsSync(f) || statSync(f).mtimeMs < newest)) {
  console.error("prepack: compiling the TypeScript facade (tsc)");
  const tsc = path.join(pkg, "node_modules", ".bin", "tsc");
  if (!existsSync(tsc)) {
    console.error("prepack: typescript is not installed: run npm ci in pkg/ (or bash scripts/setup)");
    process.exit(1);
  }
  execFileSync(tsc, ["-p", path.join(pkg, "tsconfig.json")], { stdio: "inherit" });
}
if (!existsSync(path.join(dist, "wasm/webgpu/realreg_bg.wasm")))
  console.error('prepack: note: no WebGPU artifact in dist (a CPU-only tarball: backend "webgpu" answers BACKEND_UNAVAILABLE)');
