/**
 * realreg — 6D object pose from a depth capture and a CAD mesh, in WebAssembly.
 *
 * ```js
 * import { Registrar, loadMesh, readDepthPng, depthToPoints } from "realreg";
 * const reg = await Registrar.create();                     // CPU, bundled BPNet weights
 * const model = loadMesh(plyBytes, "ply");
 * const scene = depthToPoints(readDepthPng(pngBytes), { K, depthScale: 1, mask });
 * const r = await reg.register(model, scene, { method: "bpnet", refine: "icp" });
 * r.cameraFromModel; // Float32Array(16), column-major (three.js Matrix4.fromArray)
 * ```
 */

export { init, init as default, limits, type Limits } from "./wasm.js";
export type { WasmSource } from "./wasm.js";
export { Registrar } from "./registrar.js";
export {
  loadMesh,
  loadCloud,
  readDepthPng,
  readMaskPng,
  depthToPoints,
  sampleSurface,
  visibleMask,
  poseFromBop,
  poseToBop,
} from "./io.js";
export type { MeshFormat, CloudFormat } from "./io.js";
export { RealregError, ERROR_CODES } from "./errors.js";
export type { ErrorCode } from "./errors.js";
export { bundledWeightsUrl } from "./weights.js";
export type * from "./types.js";
