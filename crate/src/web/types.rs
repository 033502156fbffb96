//! The TypeScript declarations of the options objects and result shapes (a typescript custom
//! section), and the extern types that name them in the exports' signatures.

use wasm_bindgen::prelude::*;

#[wasm_bindgen(typescript_custom_section)]
const TS_TYPES: &'static str = r#"
/** Options of `depthToPointsWith` (lengths in the depth's metric unit). */
export interface RawDepthOptions {
  width: number;
  height: number;
  /** Row-major 3×3 pinhole intrinsics `[fx,0,cx, 0,fy,cy, 0,0,1]`. */
  K: ArrayLike<number>;
  /** Metric depth = raw × depthScale (default 1; BOP: millimetres). */
  depthScale?: number;
  erodeMaskPx?: number;
  maxDistanceFromMedian?: number | null;
}
/** Options of `visibleMask`. */
export interface RawVisibleMaskOptions {
  width: number;
  height: number;
  K: ArrayLike<number>;
  depthScale?: number;
  /** Visibility tolerance in the depth's metric unit (default 15, BOP's millimetres). */
  delta?: number;
}
/** Options of `WasmRegistrar.begin`. */
export interface RawRegisterOptions {
  method?: string;
  refine?: string;
  seed?: number;
  voxelSize?: number;
  maxCorrespondenceDistance?: number;
  iterations?: number;
  numSource?: number;
  numTarget?: number;
  draws?: number;
  ransac?: string;
  verify?: string;
  viewpoint?: "origin" | "unknown" | [number, number, number];
}
/** Options of `WasmRegistrar.trainer`. */
export interface RawTrainOptions {
  iters?: number;
  batch?: number;
  seed?: number;
  learningRate?: number;
  weightDecay?: number;
  numSource?: number;
  numTarget?: number;
  surfaceSamples?: number;
  fromScratch?: boolean;
}
export interface RawImage<T> { width: number; height: number; data: T }
export interface RawSample { points: Float32Array; normals: Float32Array }
"#;

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(typescript_type = "RawDepthOptions")]
    pub type RawDepthOptions;
    #[wasm_bindgen(typescript_type = "RawVisibleMaskOptions")]
    pub type RawVisibleMaskOptions;
    #[wasm_bindgen(typescript_type = "RawRegisterOptions | undefined")]
    pub type RawRegisterOptions;
    #[wasm_bindgen(typescript_type = "RawTrainOptions | undefined")]
    pub type RawTrainOptions;
    #[wasm_bindgen(typescript_type = "RawImage<Uint16Array>")]
    pub type RawDepthImage;
    #[wasm_bindgen(typescript_type = "RawImage<Uint8Array>")]
    pub type RawMaskImage;
    #[wasm_bindgen(typescript_type = "RawSample")]
    pub type RawSample;
}
