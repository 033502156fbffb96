/** `Registrar`: a backend (CPU, or WebGPU in a browser) and the BPNet weights it runs;
 * registration, pose refinement and fine-tuning, with progress and cancellation between
 * stages. */

import { RealregError, checkCallbacks, describe, guard, guardAsync, throwIfAborted, toRealregError } from "./errors.js";
import { hasWebGpu, yieldToEventLoop } from "./env.js";
import { clean, cloudOf, f32, isMesh, modelCloud, seedOf } from "./io.js";
import { type Raw, init, limits, webgpuModule } from "./wasm.js";
import { weightsBytes } from "./weights.js";
import type {
  StageName,
  CreateOptions,
  MatchProbabilities,
  ModelInput,
  RefineOptions,
  RegisterOptions,
  RegistrationResult,
  SceneInput,
  TrainResult,
  TrainerOptions,
  WeightsInfo,
  WeightsSource,
  LoadProgress,
} from "./types.js";

type RawRegistrar = InstanceType<Raw["WasmRegistrar"]>;

const CREATE_KEYS = ["backend", "fallback", "weights", "onWeightsProgress", "signal"];

function rejectUnknown(o: object, allowed: string[], what: string) {
  for (const k of Object.keys(o))
    if (!allowed.includes(k))
      throw new RealregError("INVALID_INPUT", `${what} options: unknown field \`${k}\`, expected one of ${allowed.join(", ")}`);
}


/** Frees a wasm object without masking the error in flight (a trap can leave it borrowed). */
function free(o: { free(): void }) {
  try {
    o.free();
  } catch {
    /* already reported */
  }
}

export class Registrar {
  #raw: RawRegistrar | undefined;
  /** `"cpu"` or `"webgpu"`. */
  readonly backend: "cpu" | "webgpu";
  /** Why WebGPU was not used when `fallback: "cpu"` applied (else `undefined`). */
  readonly fallbackReason: string | undefined;

  private constructor(raw: RawRegistrar, backend: "cpu" | "webgpu", fallbackReason?: string) {
    this.#raw = raw;
    this.backend = backend;
    this.fallbackReason = fallbackReason;
  }

  /** A registrar on `backend` with `weights` (default: the bundled BPNet weights). */
  static async create(options: CreateOptions = {}): Promise<Registrar> {
    if (typeof options !== "object" || options === null)
      throw new RealregError("INVALID_INPUT", `Registrar.create takes an options object, not ${describe(options)}`);
    rejectUnknown(options, CREATE_KEYS, "Registrar.create");
    const { backend = "cpu", fallback = "error", weights = "bundled", onWeightsProgress, signal } = options;
    if (!["cpu", "webgpu", "auto"].includes(backend))
      throw new RealregError("INVALID_INPUT", `backend must be "cpu", "webgpu" or "auto", not ${JSON.stringify(backend)}`);
    if (!["error", "cpu"].includes(fallback))
      throw new RealregError("INVALID_INPUT", `fallback must be "error" or "cpu", not ${JSON.stringify(fallback)}`);
    const cpu = await guardAsync(() => init());
    throwIfAborted(signal);
    let reg: Registrar | undefined;
    let fallbackReason: string | undefined;
    const noGpu = "WebGPU is not available here: navigator.gpu is missing (node, an older browser, or a page that is not a secure context)";
    // "auto" is WebGPU where it starts, else the CPU (whatever `fallback` says); either way
    // `fallbackReason` says why it is the CPU.
    if (backend === "auto" && !hasWebGpu()) fallbackReason = noGpu;
    if (backend === "webgpu" || (backend === "auto" && hasWebGpu())) {
      try {
        if (!hasWebGpu()) throw new RealregError("BACKEND_UNAVAILABLE", noGpu);
        const gpu = await webgpuModule();
        const raw = await guardAsync(() => gpu.WasmRegistrar.createWebgpu() as Promise<RawRegistrar>);
        reg = new Registrar(raw, "webgpu");
      } catch (e) {
        const err = toRealregError(e);
        if (err.code !== "BACKEND_UNAVAILABLE" || (fallback !== "cpu" && backend !== "auto")) throw err;
        fallbackReason = err.message;
      }
    }
    reg ??= new Registrar(new cpu.WasmRegistrar(), "cpu", fallbackReason);
    if (weights !== null) {
      try {
        await reg.loadWeights(weights, { onProgress: onWeightsProgress, signal });
      } catch (e) {
        reg.free();
        throw e;
      }
    }
    return reg;
  }

  #live(): RawRegistrar {
    if (!this.#raw) throw new RealregError("INVALID_INPUT", "this registrar was freed");
    return this.#raw;
  }

  /** The loaded weights' header, or `null`. */
  get weights(): WeightsInfo | null {
    return guard(() => this.#live().weightsInfo as WeightsInfo | null);
  }

  /** Loads weights (replacing the current ones). */
  async loadWeights(
    source: Exclude<WeightsSource, null>,
    options: { onProgress?: (p: LoadProgress) => void; signal?: AbortSignal } = {},
  ): Promise<WeightsInfo> {
    const bytes = await weightsBytes(source, options.onProgress, options.signal);
    throwIfAborted(options.signal);
    return guard(() => this.#live().loadWeights(bytes) as WeightsInfo);
  }

  /** Registers `model` (model frame) to `scene` (camera frame): `camera_from_model`. */
  register(model: ModelInput, scene: SceneInput, options: RegisterOptions = {}): Promise<RegistrationResult> {
    return this.#run(model, scene, options, "register");
  }

  /** Refines a start pose with ICP (`method: "icp"` or `"icp-plane"`). */
  refinePose(model: ModelInput, scene: SceneInput, options: RefineOptions): Promise<RegistrationResult> {
    if (typeof options !== "object" || options === null || options.initCameraFromModel === undefined)
      return Promise.reject(new RealregError("INVALID_INPUT", "refinePose needs options with initCameraFromModel"));
    if (options.method !== undefined && options.method !== "icp" && options.method !== "icp-plane")
      return Promise.reject(
        new RealregError("UNKNOWN_METHOD", `refinePose refines with "icp" or "icp-plane", not ${JSON.stringify(options.method)}`),
      );
    return this.#run(model, scene, options as RegisterOptions, "refine");
  }

  async #run(model: ModelInput, scene: SceneInput, options: RegisterOptions, kind: "register" | "refine") {
    if (typeof options !== "object" || options === null)
      throw new RealregError("INVALID_INPUT", `options must be an object, not ${describe(options)}`);
    const { onProgress, signal, initCameraFromModel, modelSamples, refine, ...rest } = options;
    checkCallbacks(onProgress, signal);
    throwIfAborted(signal);
    const raw = this.#live();
    const seed = seedOf(rest.seed);
    if (modelSamples !== undefined && !isMesh(model))
      throw new RealregError("INVALID_INPUT", "modelSamples is the number of points sampled from a mesh model; this model is a cloud");
    const m = modelCloud(model, modelSamples ?? limits().modelSamples, seed ?? 0);
    const s = cloudOf(scene, "scene");
    const init = initCameraFromModel === undefined ? undefined : f32(initCameraFromModel, "initCameraFromModel", 16);
    // A typed array is as good as [x, y, z] (the core reads plain arrays).
    const viewpoint = ArrayBuffer.isView(rest.viewpoint) ? Array.from(rest.viewpoint as unknown as ArrayLike<number>) : rest.viewpoint;
    const opts = clean({ ...rest, seed, refine: refine === null ? "none" : refine, viewpoint });
    const job = guard(() => raw.begin(m.points, m.normals, s.points, s.normals, init, opts as never, kind));
    try {
      const stages = guard(() => job.stages()) as StageName[];
      const steps = stages.length;
      for (let step = 0; step < steps; step++) {
        throwIfAborted(signal);
        onProgress?.({ stage: stages[step], step, steps });
        // An abort from the progress callback itself stops before the stage it announced.
        throwIfAborted(signal);
        // A stage that refines many ICP starts runs a slice of them per call: between slices
        // the abort is checked and progress reports how many starts are done.
        for (;;) {
          const finished = guard(() => job.needsAsync())
            ? ((await guardAsync(() => job.runAsync())) as boolean)
            : guard(() => job.run());
          // Let queued events in (a Worker's abort message) before the next stage or slice.
          if (signal) await yieldToEventLoop();
          if (finished) break;
          throwIfAborted(signal);
          const [done, total] = guard(() => job.stageProgress()) ?? [0, 0];
          onProgress?.({ stage: stages[step], step, steps, done, total });
          // An abort from that callback stops before the next slice.
          throwIfAborted(signal);
        }
      }
      throwIfAborted(signal);
      // The result first: it can still fail (a pose nothing supports), and "done" comes last.
      const result = guard(() => job.result() as RegistrationResult);
      onProgress?.({ stage: "done", step: steps, steps });
      return result;
    } finally {
      free(job);
    }
  }

  /** BPNet's matching probabilities for two clouds as given (normalised units). */
  async matchProbabilities(source: Float32Array, target: Float32Array): Promise<MatchProbabilities> {
    // async: a bad argument or a freed registrar rejects the promise rather than throwing.
    const raw = this.#live();
    const s = f32(source, "source");
    const t = f32(target, "target");
    return guardAsync(() => raw.matchProbabilities(s, t) as Promise<MatchProbabilities>);
  }

  /**
   * Fine-tunes BPNet on synthetic pairs rendered from `mesh` (full-SO(3) poses, the training
   * protocol), `iters` optimiser steps of `batch` pairs on this registrar's backend; returns
   * the new weights file and uses it from then on.
   */
  async trainer(options: TrainerOptions): Promise<TrainResult> {
    if (typeof options !== "object" || options === null)
      throw new RealregError("INVALID_INPUT", "trainer needs an options object with a mesh");
    const { mesh, onProgress, signal, ...rest } = options;
    checkCallbacks(onProgress, signal);
    if (!isMesh(mesh)) throw new RealregError("INVALID_INPUT", `trainer: mesh must be what loadMesh returns, not ${describe(mesh)}`);
    throwIfAborted(signal);
    const raw = this.#live();
    const opts = clean({ ...rest, seed: seedOf(rest.seed) });
    const t = guard(() => raw.trainer(mesh.vertices, mesh.triangles, opts as never));
    try {
      const iters = guard(() => t.iters);
      const needsAsync = guard(() => t.needsAsync());
      for (let i = 0; i < iters; i++) {
        throwIfAborted(signal);
        const s = needsAsync ? await guardAsync(() => t.stepAsync()) : guard(() => t.step());
        onProgress?.(s);
        await yieldToEventLoop();
      }
      throwIfAborted(signal);
      const weights = needsAsync ? ((await guardAsync(() => t.finishAsync())) as Uint8Array) : guard(() => t.finish());
      return { weights, weightsInfo: this.weights as WeightsInfo, losses: Array.from(guard(() => t.losses())) };
    } finally {
      free(t);
    }
  }

  /** Releases the wasm memory of this registrar; later calls throw. */
  free(): void {
    this.#raw?.free();
    this.#raw = undefined;
  }
}
