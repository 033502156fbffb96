// WebAssembly side of the BPNet forward benchmark (realreg::net::bench) under node.
//   node tests/node/bench_net.mjs [SIZE] [REPEAT] [PKG_DIR]
// PKG_DIR (default target/wasm-node-simd) holds `wasm-bindgen --target nodejs` output
// (scripts/bench-net builds it). Prints the report as one JSON line.
import { createRequire } from "node:module";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const [size = "small", repeat = "5", pkg] = process.argv.slice(2);
const dir = path.resolve(pkg ?? path.join(here, "..", "..", "target", "wasm-node-simd"));
const realreg = createRequire(import.meta.url)(path.join(dir, "realreg.js"));
console.log(realreg.benchNet(size, Number(repeat)));
