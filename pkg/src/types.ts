/** The package's data types: plain objects of typed arrays (structured-cloneable, so they
 * cross a Worker boundary as they are). */

/** A triangle mesh, as `loadMesh` returns it (model frame, the file's unit). */
export interface Mesh {
  kind: "mesh";
  /** xyz interleaved. */
  vertices: Float32Array;
  /** Three vertex indices per triangle. */
  triangles: Uint32Array;
}

/** A point cloud with optional per-point normals (xyz interleaved). */
export interface Cloud {
  kind?: "cloud";
  points: Float32Array;
  normals?: Float32Array;
}

/** What `register` takes as the model: a mesh (surface-sampled, 50 000 points by default),
 * a cloud, or xyz interleaved. */
export type ModelInput = Mesh | Cloud | Float32Array;
/** What `register` takes as the scene (camera frame): `depthToPoints`' output, or a cloud. */
export type SceneInput = Cloud | Float32Array;

/** A 16-bit depth image (raw sensor values, row-major). */
export interface DepthImage {
  width: number;
  height: number;
  data: Uint16Array;
}

/** A binary mask (one byte per pixel, non-zero = set). */
export interface MaskImage {
  width: number;
  height: number;
  data: Uint8Array;
}

/** A 4×4 column-major matrix (three.js `Matrix4.fromArray`, WebGPU, glam). */
export type Matrix4 = Float32Array | ArrayLike<number>;

export interface DepthToPointsOptions {
  /** Image size; taken from `depth` when it is a `DepthImage`. */
  width?: number;
  height?: number;
  /** Row-major pinhole intrinsics `[fx, 0, cx, 0, fy, cy, 0, 0, 1]` (OpenCV: +Z forward, +Y down). */
  K: ArrayLike<number>;
  /** Metric depth = raw × depthScale (default 1; BOP's depth is in mm with scale 1). */
  depthScale?: number;
  /** Only these pixels (same size as the image). */
  mask?: Uint8Array | MaskImage;
  /** Erode the mask by a (2r+1)² square first (default 0). */
  erodeMaskPx?: number;
  /** Drop points whose depth is farther than this from the median depth. */
  maxDistanceFromMedian?: number;
}

export interface VisibleMaskOptions {
  width?: number;
  height?: number;
  K: ArrayLike<number>;
  depthScale?: number;
  /** Pose of the mesh in the camera frame (column-major 4×4). */
  cameraFromModel: Matrix4;
  /** Tolerance in the depth's metric unit (default 15: BOP's millimetres). */
  delta?: number;
}

/** A registration's stages (`Registrar.register` / `refinePose`), in the order they run. */
export type StageName = "prepare" | "method" | "network" | "verify" | "refine" | "done";

/** A progress event: stages arrive in order, `step` counts from 0 to `steps`; the last event
 * is `{ stage: "done", step: steps }`. A stage that refines many ICP starts (`method` of
 * `icp-multistart`, `verify`, `refine: "icp-flips"`) runs in slices of 8 starts; after each
 * slice but the last, another event of the same stage and step says how far it is. */
export interface ProgressEvent {
  stage: StageName;
  step: number;
  steps: number;
  /** Within a stage run in slices: ICP starts refined so far. */
  done?: number;
  /** Within a stage run in slices: ICP starts in all. */
  total?: number;
}

export type MethodName = "icp" | "icp-plane" | "icp-multistart" | "fgr" | "ransac" | "teaser" | "ppf" | "bpnet" | "dcp" | "prnet" | "idam" | "idam-m";

export interface RegisterOptions {
  /** Default `"bpnet"` (needs weights; bundled ones load by default). */
  method?: MethodName;
  /** `"icp"` (default for `register`) or `"none"`. */
  refine?: "icp" | "icp-flips" | "none" | null;
  /** Start pose of the ICP methods (column-major 4×4). */
  initCameraFromModel?: Matrix4;
  /** Seed of randomised steps (surface sampling, subsampling, RANSAC, FGR). Default 0. */
  seed?: number;
  /** One voxel edge for both clouds, in their unit. Default 0.03 × the model's diameter. */
  voxelSize?: number;
  /** ICP / inlier distance, in the clouds' unit. Default 3 voxels. */
  maxCorrespondenceDistance?: number;
  /** Iteration cap of the method itself (ICP 30, FGR 64, RANSAC 100 000, TEASER++ 100); the
   * refinement (`refine`, `"icp"` by default) runs its own ICP after it, so the result's
   * `iterations` are the refinement's and `coarse.iterations` the method's. */
  iterations?: number;
  /** BPNet's input sizes after preparation (default: the sizes the loaded weights were trained
   * on, in their header's `config.input`; the bundled weights: 256 / 192). */
  numSource?: number;
  numTarget?: number;
  /** Independent subsamplings of a learned method's input, 1 to 16 (default 1): every draw's
   * poses become hypotheses of the `"icp-flips"` refinement (multi-hypothesis inference;
   * each draw costs one more network pass). */
  draws?: number;
  /** The form of `"ransac"`: `"lo"` (default; local optimisation — the 16 best distinct poses,
   * each refitted on its inliers, the best by view score) or `"open3d"` (Open3D's: the best
   * hypothesis by fitness, refitted once). */
  ransac?: "lo" | "open3d";
  /** How a learned method picks its coarse pose among its hypotheses (its RANSAC poses on the
   * score map, of every draw): `"icp"` (default; the one ICP takes to the best view score — each
   * hypothesis checked against the scene, as PPF checks its candidates), `"view"` (the best
   * view score as it stands) or `"first"` (the network's first pose, the paper's single pass). */
  verify?: "icp" | "view" | "first";
  /** Where the camera that saw the scene is, in the scene's frame and unit: `"origin"`
   * (default: the scene is in the camera frame, as `depthToPoints` gives it), `"unknown"` (no
   * single camera — merged scans, a cloud in a world frame: the scene's normals are oriented
   * along its surface and the refinement fits the whole model, not its camera-facing side),
   * or the camera centre `[x, y, z]` (an array or a typed array of 3). */
  viewpoint?: "origin" | "unknown" | [number, number, number] | Float32Array | Float64Array;
  /** Surface samples when the model is a mesh (default 50 000, as the CLI). */
  modelSamples?: number;
  onProgress?: (e: ProgressEvent) => void;
  signal?: AbortSignal;
}

export interface RefineOptions extends Omit<RegisterOptions, "method" | "initCameraFromModel"> {
  /** Start pose (required). */
  initCameraFromModel: Matrix4;
  /** `"icp"` (default) or `"icp-plane"`. */
  method?: "icp" | "icp-plane";
}

/** One stage's pose and inlier statistics. */
export interface PoseResult {
  /** `x_cam = R · x_model + t`, column-major 4×4. */
  cameraFromModel: Float32Array;
  /** BOP `cam_R_m2c`: row-major 3×3. */
  rotation: number[];
  /** BOP `cam_t_m2c`, in the clouds' unit. */
  translation: number[];
  /** Inliers / model points (after voxelisation), in [0, 1]. */
  fitness: number;
  inlierRmse: number;
  inliers: number;
  converged: boolean;
  iterations: number;
}

export interface RegistrationResult extends PoseResult {
  method: MethodName;
  refine: "icp" | "icp-flips" | null;
  backend: "cpu" | "webgpu";
  voxelSize: number;
  maxCorrespondenceDistance: number;
  modelPoints: number;
  targetPoints: number;
  /**
   * How well the final pose explains the observation, in [0, 1]: the share of the model's
   * camera-facing points with an observed point within one voxel, times the share of observed
   * points within one voxel of the model (the view score).
   */
  confidence: number;
  /** `confidence` below the library's threshold (0.25): check this pose by eye. */
  lowConfidence: boolean;
  /** BPNet: correspondences that went into Kabsch. */
  correspondences?: number;
  /**
   * BPNet: the matches its coarse pose came from (hard selection's kept columns, or the
   * RANSAC inlier candidates of the hypothesis `verify` kept), 6 floats each: the model-frame
   * source point, then the camera-frame target point (model units). Draw
   * `coarse.cameraFromModel · source → target`.
   */
  matches?: Float32Array;
  /** The method's pose before refinement (when refined). */
  coarse?: PoseResult;
  /**
   * Milliseconds by stage; `total` = prepare + method + refine. `fpfh`: the FPFH features of
   * the methods that use them (RANSAC, FGR, TEASER++), part of `method`; absent otherwise.
   * `verify`: a learned method's hypothesis verification (the `verify` stage), part of
   * `method`; absent under `verify: "first"` and for the classical methods.
   */
  timingsMs: { prepare: number; method: number; refine: number; total: number; fpfh?: number; verify?: number };
}

/** Where weights come from: bytes, a URL (fetched; in node also a file path or file URL),
 * `"bundled"` (default), or `null` for none (classical methods only). */
export type WeightsSource = ArrayBuffer | Uint8Array | string | URL | "bundled" | null;

export interface WeightsInfo {
  model: string;
  preset: string;
  params: number;
  bytes: number;
  crc32: number;
  notes: Record<string, unknown>;
}

export interface LoadProgress {
  loaded: number;
  /** 0 when unknown. */
  total: number;
}

export interface CreateOptions {
  /** `"cpu"` (default), `"webgpu"`, or `"auto"` (WebGPU where `navigator.gpu` exists). */
  backend?: "cpu" | "webgpu" | "auto";
  /** When WebGPU cannot start: `"error"` (default: BACKEND_UNAVAILABLE) or `"cpu"`. */
  fallback?: "error" | "cpu";
  weights?: WeightsSource;
  /** Download progress of the weights. */
  onWeightsProgress?: (p: LoadProgress) => void;
  signal?: AbortSignal;
}

export interface TrainerOptions {
  /** The object to specialise to: synthetic pairs are rendered from it. */
  mesh: Mesh;
  /** Optimiser steps (default 20). */
  iters?: number;
  /** Pairs per step (default 4). */
  batch?: number;
  seed?: number;
  /** Adam's learning rate (default 1e-4). */
  learningRate?: number;
  weightDecay?: number;
  numSource?: number;
  numTarget?: number;
  surfaceSamples?: number;
  /** Start from fresh weights instead of the loaded ones. */
  fromScratch?: boolean;
  onProgress?: (e: TrainProgress) => void;
  signal?: AbortSignal;
}

export interface TrainProgress {
  iteration: number;
  iters: number;
  loss: number;
}

export interface TrainResult {
  /** The new weights file (the registrar already uses them). */
  weights: Uint8Array;
  weightsInfo: WeightsInfo;
  losses: number[];
}

export interface MatchProbabilities {
  /** Row-major `rows × cols`; with Sinkhorn the last row and column are the outlier bins. */
  values: Float32Array;
  rows: number;
  cols: number;
}
