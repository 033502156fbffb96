/** The Worker side of `realreg/worker`: one `Registrar` per Worker, meshes kept by id,
 * progress and results posted back (typed arrays transferred), aborts honoured between
 * stages. Loaded by `RegistrarWorker.create`; not imported directly. */

import { Registrar } from "./registrar.js";
import { RealregError, serializeError } from "./errors.js";
import { isNode, nodeBuiltin } from "./env.js";
import { depthToPoints, loadMesh, readDepthPng, readMaskPng, visibleMask } from "./io.js";
import { init } from "./wasm.js";
import { type FromWorker, type ToWorker, transferables } from "./protocol.js";
import type { CreateOptions, Mesh, ModelInput } from "./types.js";

interface Port {
  post(msg: FromWorker, transfer: ArrayBuffer[]): void;
  listen(f: (msg: ToWorker) => void): void;
}

async function port(): Promise<Port> {
  if (isNode) {
    const { parentPort } = await nodeBuiltin<{
      parentPort: { postMessage(m: unknown, t?: ArrayBuffer[]): void; on(e: "message", f: (m: ToWorker) => void): void };
    }>("worker_threads");
    return { post: (m, t) => parentPort.postMessage(m, t), listen: (f) => parentPort.on("message", f) };
  }
  const scope = globalThis as unknown as {
    postMessage(m: unknown, t: ArrayBuffer[]): void;
    addEventListener(e: "message", f: (ev: { data: ToWorker }) => void): void;
  };
  return { post: (m, t) => scope.postMessage(m, t), listen: (f) => scope.addEventListener("message", (ev) => f(ev.data)) };
}

let registrar: Registrar | undefined;
const meshes = new Map<number, Mesh>();
let nextMesh = 1;
const controllers = new Map<number, AbortController>();

function live(): Registrar {
  if (!registrar) throw new RealregError("INVALID_INPUT", "the worker's registrar is not created (or was freed)");
  return registrar;
}

/** A mesh handle from `RegistrarWorker.loadMesh` becomes the mesh it names. */
function model(m: ModelInput | { kind: "worker-mesh"; id: number }): ModelInput {
  if (typeof m === "object" && m !== null && (m as { kind?: string }).kind === "worker-mesh") {
    const mesh = meshes.get((m as { id: number }).id);
    if (!mesh) throw new RealregError("INVALID_INPUT", "this mesh handle was released or belongs to another worker");
    return mesh;
  }
  return m as ModelInput;
}

type Handler = (args: any[], ctx: { signal: AbortSignal; progress: (e: unknown) => void }) => unknown;

const handlers: Record<string, Handler> = {
  async create([opts], ctx) {
    const { weightsProgress, ...rest } = (opts ?? {}) as Omit<CreateOptions, "onWeightsProgress" | "signal"> & {
      weightsProgress?: boolean;
    };
    registrar?.free();
    registrar = await Registrar.create({
      ...rest,
      signal: ctx.signal,
      onWeightsProgress: weightsProgress ? ctx.progress : undefined,
    });
    return { backend: registrar.backend, fallbackReason: registrar.fallbackReason, weights: registrar.weights };
  },
  weights: () => live().weights,
  loadWeights: ([source, progress], ctx) =>
    live().loadWeights(source, { onProgress: progress ? ctx.progress : undefined, signal: ctx.signal }),
  register: ([m, scene, opts], ctx) =>
    live().register(model(m), scene, { ...opts, signal: ctx.signal, onProgress: opts?.progress ? ctx.progress : undefined, progress: undefined }),
  refinePose: ([m, scene, opts], ctx) =>
    live().refinePose(model(m), scene, { ...opts, signal: ctx.signal, onProgress: opts?.progress ? ctx.progress : undefined, progress: undefined }),
  matchProbabilities: ([s, t]) => live().matchProbabilities(s, t),
  trainer: ([opts], ctx) =>
    live().trainer({ ...opts, mesh: model(opts?.mesh), signal: ctx.signal, onProgress: opts?.progress ? ctx.progress : undefined, progress: undefined }),
  loadMesh([bytes, format]) {
    const mesh = loadMesh(bytes, format);
    const id = nextMesh++;
    meshes.set(id, mesh);
    return { kind: "worker-mesh", id, vertexCount: mesh.vertices.length / 3, triangleCount: mesh.triangles.length / 3 };
  },
  releaseMesh([handle]) {
    meshes.delete(handle?.id);
  },
  readDepthPng: ([bytes]) => readDepthPng(bytes),
  readMaskPng: ([bytes]) => readMaskPng(bytes),
  depthToPoints: ([depth, opts]) => depthToPoints(depth, opts),
  visibleMask: ([m, depth, opts]) => visibleMask(model(m) as Mesh, depth, opts),
  free() {
    registrar?.free();
    registrar = undefined;
    meshes.clear();
  },
};

async function main() {
  const p = await port();
  p.listen(async (msg) => {
    if (msg.type === "abort") {
      controllers.get(msg.id)?.abort();
      return;
    }
    const controller = new AbortController();
    controllers.set(msg.id, controller);
    try {
      await init();
      const handler = handlers[msg.method];
      if (!handler) throw new RealregError("INVALID_INPUT", `the worker has no method ${msg.method}`);
      const progress = (event: unknown) => p.post({ type: "progress", id: msg.id, event }, []);
      const value = await handler(msg.args, { signal: controller.signal, progress });
      p.post({ type: "result", id: msg.id, value }, transferables(value));
    } catch (e) {
      p.post({ type: "error", id: msg.id, error: serializeError(e) }, []);
    } finally {
      controllers.delete(msg.id);
    }
  });
}

main();
