// Runs in headless Chromium: BPNet on the WebGPU backend against the CPU backend, same
// weights, same input; every WebGPU readback is asynchronous (a synchronous one panics in
// wasm), and the page's event loop keeps running while the GPU works.
import { RegistrarWorker } from "/dist/worker.js";
import { Registrar, loadMesh, sampleSurface, readDepthPng, depthToPoints, visibleMask, poseFromBop } from "/dist/index.js";

const log = (s) => {
  console.log(s);
  document.getElementById("log").textContent += s + "\n";
};

async function bytes(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: ${r.status}`);
  return new Uint8Array(await r.arrayBuffer());
}

/** Keeps a timer ticking while `f` runs: ticks > 0 means the page never blocked for long. */
async function ticking(f) {
  let ticks = 0;
  const id = setInterval(() => ticks++, 5);
  const t0 = performance.now();
  try {
    const value = await f();
    return { value, ticks, ms: performance.now() - t0 };
  } finally {
    clearInterval(id);
  }
}

/** `n` points of the unit-normalised cloud (deterministic stride). */
function pick(points, n, offset = 0) {
  const count = points.length / 3;
  const out = new Float32Array(3 * n);
  let c = [0, 0, 0], r = 0;
  for (let i = 0; i < count; i++) for (let k = 0; k < 3; k++) c[k] += points[3 * i + k] / count;
  for (let i = 0; i < count; i++) r = Math.max(r, Math.hypot(points[3 * i] - c[0], points[3 * i + 1] - c[1], points[3 * i + 2] - c[2]));
  for (let j = 0; j < n; j++) {
    const i = Math.floor(((j + offset) * count) / (n + offset)) % count;
    for (let k = 0; k < 3; k++) out[3 * j + k] = (points[3 * i + k] - c[k]) / r;
  }
  return out;
}

async function main() {
  const result = { gpu: !!navigator.gpu };
  if (!navigator.gpu) throw new Error("navigator.gpu is missing in this page");
  const adapter = await navigator.gpu.requestAdapter();
  result.adapter = adapter ? (adapter.info?.description || adapter.info?.vendor || "an adapter") : null;
  const weights = await bytes("/dist/weights/bpnet-small.rrw");
  const cpu = await Registrar.create({ backend: "cpu", weights });
  let progress = 0;
  const t0 = performance.now();
  const gpu = await Registrar.create({ backend: "webgpu", weights, onWeightsProgress: () => progress++ });
  result.webgpuInitMs = performance.now() - t0;
  result.backend = gpu.backend;
  log(`backends: ${cpu.backend} / ${gpu.backend} (${result.adapter})`);

  // The real mesh and frame (LM-O object 5), cut to small clouds: SwiftShader is a CPU.
  const D = "/data/bop_lmo_sample";
  const mesh = loadMesh(await bytes(`${D}/models/obj_000005.ply`), "ply");
  const depth = readDepthPng(await bytes(`${D}/test/000002/depth/000003.png`));
  const cam = (await (await fetch(`${D}/test/000002/scene_camera.json`)).json())["3"];
  const gt = (await (await fetch(`${D}/test/000002/scene_gt.json`)).json())["3"].find((o) => o.obj_id === 5);
  const gtPose = poseFromBop(gt.cam_R_m2c, gt.cam_t_m2c);
  const mask = visibleMask(mesh, depth, { K: cam.cam_K, cameraFromModel: gtPose });
  const scene = depthToPoints(depth, { K: cam.cam_K, depthScale: cam.depth_scale, mask });
  const source = pick(sampleSurface(mesh, 4096, 0).points, 256);
  const target = pick(scene, 192, 7);

  const c = await cpu.matchProbabilities(source, target);
  const g = await ticking(() => gpu.matchProbabilities(source, target));
  let maxDiff = 0;
  for (let i = 0; i < c.values.length; i++) maxDiff = Math.max(maxDiff, Math.abs(c.values[i] - g.value.values[i]));
  Object.assign(result, { rows: g.value.rows, cols: g.value.cols, maxDiff, forwardMs: g.ms, forwardTicks: g.ticks });
  log(`forward ${g.value.rows}×${g.value.cols}: max |P_webgpu − P_cpu| = ${maxDiff.toExponential(3)}, ${g.ms.toFixed(0)} ms, ${g.ticks} timer ticks`);

  // The same forward through realreg/worker on WebGPU: the page itself keeps running (the
  // main-thread registrar above spends its time in burn's kernel preparation on the page).
  const w = await RegistrarWorker.create({ backend: "webgpu", weights: weights.slice() });
  const gw = await ticking(() => w.matchProbabilities(source.slice(), target.slice()));
  let maxDiffWorker = 0;
  for (let i = 0; i < c.values.length; i++) maxDiffWorker = Math.max(maxDiffWorker, Math.abs(c.values[i] - gw.value.values[i]));
  Object.assign(result, { workerBackend: w.backend, maxDiffWorker, workerForwardMs: gw.ms, workerTicks: gw.ticks });
  log(`worker forward on ${w.backend}: max diff ${maxDiffWorker.toExponential(3)}, ${gw.ms.toFixed(0)} ms, ${gw.ticks} timer ticks of 5 ms on the page`);
  await w.free();

  // The whole registration on WebGPU (async readback in the network stage), vs the CPU.
  const opts = { method: "bpnet", refine: "icp", numSource: 256, numTarget: 192 };
  const stages = [];
  const rc = await cpu.register(mesh, scene, opts).catch((e) => ({ error: `${e.code}: ${e.message}` }));
  const rg = await ticking(() =>
    gpu.register(mesh, scene, { ...opts, onProgress: (e) => stages.push(e.stage) }).catch((e) => ({ error: `${e.code}: ${e.message}` })),
  );
  result.registerStages = stages;
  result.registerMs = rg.ms;
  result.registerTicks = rg.ticks;
  if (rc.error || rg.value.error) {
    result.registerCpu = rc.error ?? "ok";
    result.registerGpu = rg.value.error ?? "ok";
  } else {
    result.registerBackend = rg.value.backend;
    result.poseDiff = Math.max(...rc.cameraFromModel.map((v, i) => Math.abs(v - rg.value.cameraFromModel[i]) / (i >= 12 ? 100 : 1)));
    result.correspondences = [rc.correspondences, rg.value.correspondences];
  }
  log(`register on webgpu: ${JSON.stringify({ stages, ms: rg.ms, poseDiff: result.poseDiff, err: result.registerGpu })}`);

  // Fine-tuning on WebGPU (forward, backward and Adam on the GPU; the loss and, at the end,
  // the parameters read back asynchronously) against the same steps on the CPU: same
  // weights, same seed, so the same synthetic pairs and the same losses.
  const topts = { mesh, iters: 2, batch: 1, numSource: 64, numTarget: 48, surfaceSamples: 512, seed: 9 };
  const tc = await cpu.trainer(topts).catch((e) => ({ error: `${e.code}: ${e.message}` }));
  const tr = await ticking(() => gpu.trainer(topts).catch((e) => ({ error: `${e.code}: ${e.message}` })));
  if (tc.error || tr.value.error) {
    result.trainer = { cpu: tc.error ?? "ok", webgpu: tr.value.error ?? "ok" };
  } else {
    // The fine-tuned networks, each on its own backend, on the forward input of above.
    const pc = await cpu.matchProbabilities(source, target);
    const pg = await gpu.matchProbabilities(source, target);
    let tunedDiff = 0;
    for (let i = 0; i < pc.values.length; i++) tunedDiff = Math.max(tunedDiff, Math.abs(pc.values[i] - pg.values[i]));
    let changed = 0;
    for (let i = 0; i < pc.values.length; i++) changed = Math.max(changed, Math.abs(pg.values[i] - g.value.values[i]));
    result.trainer = {
      lossesCpu: tc.losses,
      lossesWebgpu: tr.value.losses,
      backendNote: tr.value.weightsInfo.notes.backend,
      weightsBytes: [tc.weights.length, tr.value.weights.length],
      tunedDiff,
      changed,
      ms: tr.ms,
      ticks: tr.ticks,
    };
  }
  log(`trainer on webgpu: ${JSON.stringify(result.trainer)}`);
  return result;
}

main().then(
  (r) => (window.__result = { ok: true, ...r }),
  (e) => (window.__result = { ok: false, error: `${e?.code ?? e?.name}: ${e?.message}`, stack: e?.stack }),
);
