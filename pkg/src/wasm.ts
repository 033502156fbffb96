/**
 * Loading the two wasm artifacts: `wasm/cpu` (default, ~3 MB) and `wasm/webgpu` (the larger
 * one with burn-wgpu, loaded only when a registrar asks for WebGPU). In node the `.wasm` is
 * read from beside this file; in browsers it is fetched from its URL (bundlers such as Vite
 * see the `new URL(…, import.meta.url)` and ship it).
 */

import * as cpu from "./wasm/cpu/realreg.js";
import { RealregError } from "./errors.js";
import { isNode, nodeFs, readFileUrl } from "./env.js";

export type Raw = typeof cpu;

let cpuReady: Promise<Raw> | undefined;
let cpuSync = false;
let webgpuReady: Promise<Raw> | undefined;

const cpuWasmUrl = () => new URL("./wasm/cpu/realreg_bg.wasm", import.meta.url);
const webgpuWasmUrl = () => new URL("./wasm/webgpu/realreg_bg.wasm", import.meta.url);

/** What `init` accepts: nothing (find the bundled `.wasm`), its URL, its bytes, or a
 * compiled `WebAssembly.Module`. */
export type WasmSource = string | URL | Response | BufferSource | WebAssembly.Module;

/**
 * Initialises the CPU module. Optional in node (the first call of any function initialises
 * it synchronously); in browsers `await init()` once before the synchronous functions
 * (`Registrar.create` does it for you).
 */
export function init(source?: WasmSource): Promise<Raw> {
  if (!cpuReady) {
    cpuReady = (async () => {
      const src = source ?? (isNode ? await readFileUrl(cpuWasmUrl()) : cpuWasmUrl());
      await cpu.default({ module_or_path: src as never });
      cpuSync = true;
      return cpu;
    })();
    cpuReady.catch(() => {
      cpuReady = undefined;
    });
  }
  return cpuReady;
}

/** The CPU module for a synchronous call: initialised, or initialised now (node), or a
 * NOT_INITIALISED error (browsers, before `await init()`). */
export function rawSync(): Raw {
  if (cpuSync) return cpu;
  const fs = nodeFs();
  if (fs) {
    cpu.initSync({ module: fs.readFileSync(cpuWasmUrl()) as BufferSource });
    cpuSync = true;
    cpuReady = Promise.resolve(cpu);
    return cpu;
  }
  throw new RealregError(
    "NOT_INITIALISED",
    "realreg is not initialised: `await init()` (or `await Registrar.create()`) first",
  );
}

/** The core's limits and defaults (`boundarySchema().limits`, from the Rust constants). */
export interface Limits {
  /** Points per cloud the network takes at most (`numSource`, `numTarget`). */
  maxNetPoints: number;
  /** Surface samples of a mesh model by default. */
  modelSamples: number;
  /** Surface samples one call draws at most (`sampleSurface`'s count, `modelSamples`). */
  maxSurfaceSamples: number;
  /** `confidence` below this sets `lowConfidence` (0.25). */
  lowConfidence: number;
}

let limitsCache: Readonly<Limits> | undefined;

/** The core's [`Limits`], read once from the CPU module. */
export function limits(): Readonly<Limits> {
  return (limitsCache ??= Object.freeze((rawSync().boundarySchema() as { limits: Limits }).limits));
}

/** The WebGPU module (a separate artifact), loaded on first use. */
export function webgpuModule(): Promise<Raw> {
  if (!webgpuReady) {
    webgpuReady = (async () => {
      let mod: Raw;
      try {
        // A literal specifier, so bundlers split the WebGPU glue into its own chunk.
        // A CPU-only build ships a stand-in here whose import throws.
        // @ts-ignore -- the artifact may be absent at compile time (a CPU-only build)
        mod = (await import("./wasm/webgpu/realreg.js")) as Raw;
      } catch (e) {
        throw new RealregError(
          "BACKEND_UNAVAILABLE",
          "this build of the package has no WebGPU artifact (dist/wasm/webgpu): build it with `bash scripts/build-pkg` (without --cpu)",
          { cause: e },
        );
      }
      const src = isNode ? await readFileUrl(webgpuWasmUrl()) : webgpuWasmUrl();
      await mod.default({ module_or_path: src as never });
      if (!mod.webgpuCompiled()) {
        throw new RealregError("BACKEND_UNAVAILABLE", "the WebGPU artifact was built without the webgpu feature");
      }
      return mod;
    })();
    webgpuReady.catch(() => {
      webgpuReady = undefined;
    });
  }
  return webgpuReady;
}
