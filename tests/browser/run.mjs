// The WebGPU test in headless Chromium (TOOLCHAIN.md's flags: --enable-unsafe-webgpu and no
// --disable-gpu, page on http://127.0.0.1 → a SwiftShader adapter): BPNet forward on WebGPU
// equals the CPU result within 1e-3, with asynchronous readbacks only; fine-tuning on WebGPU
// gives the CPU's losses and network.
//   node tests/browser/run.mjs        (needs pkg/dist with the WebGPU artifact, /usr/bin/chromium)
import { existsSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { createRequire } from "node:module";
import { serve } from "./server.mjs";

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, "../..");
const data = process.env.REALREG_DATA ?? path.resolve(root, "../shared/data");
const chromium = process.env.CHROMIUM ?? "/usr/bin/chromium";
const fail = (m) => {
  console.error(`browser test: FAILED: ${m}`);
  process.exit(1);
};
if (!existsSync(chromium)) fail(`${chromium} is missing (apt-get install chromium; scripts/setup --browser does it)`);
if (!existsSync(path.join(root, "pkg/dist/wasm/webgpu/realreg_bg.wasm")))
  fail("pkg/dist has no WebGPU artifact: bash scripts/build-pkg (without --cpu)");
if (!existsSync(path.join(data, "bop_lmo_sample"))) fail(`real-data directory ${data}/bop_lmo_sample is missing`);

const { chromium: pw } = createRequire(path.join(root, "pkg/package.json"))("playwright-core");
const server = await serve(data);
const url = `http://127.0.0.1:${server.address().port}/`;
const browser = await pw.launch({
  executablePath: chromium,
  args: [
    "--headless=new",
    "--no-sandbox",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-webgpu",
  ],
});
let result;
try {
  const page = await browser.newPage();
  page.on("console", (m) => console.log(`[page] ${m.text()}`));
  page.on("pageerror", (e) => console.log(`[page error] ${e.message}`));
  await page.goto(url);
  await page.waitForFunction(() => window.__result, null, { timeout: 900_000, polling: 500 });
  result = await page.evaluate(() => window.__result);
  console.log((await page.textContent("#log")).trim());
} finally {
  await browser.close();
  server.close();
}
console.log(JSON.stringify(result, null, 1));
if (!result.ok) fail(result.error);
const checks = [
  [result.backend === "webgpu", `the WebGPU registrar runs on ${result.backend}`],
  [result.maxDiff <= 1e-3, `max |P_webgpu − P_cpu| = ${result.maxDiff} (≤ 1e-3)`],
  [result.workerBackend === "webgpu" && result.maxDiffWorker <= 1e-3, `in realreg/worker on ${result.workerBackend}: max diff ${result.maxDiffWorker}`],
  // A 5 ms timer on the page: at least a quarter of its ticks while the worker computes.
  [result.workerTicks >= result.workerForwardMs / 20, `the page kept running during the worker's WebGPU forward (${result.workerTicks} ticks in ${Math.round(result.workerForwardMs)} ms)`],
  [result.registerStages.join() === "prepare,network,verify,refine,done", `register stages ${result.registerStages}`],
  [!result.registerGpu || result.registerGpu === result.registerCpu, `register on WebGPU: ${result.registerGpu ?? "a pose"}`],
  [
    (() => {
      const t = result.trainer;
      const close = (a, b) => a.length === b.length && a.every((v, i) => Math.abs(v - b[i]) <= 1e-3 * Math.max(1, Math.abs(v)));
      return !!t.lossesWebgpu && t.backendNote === "webgpu" && close(t.lossesWebgpu, t.lossesCpu) && t.tunedDiff <= 1e-3 && t.changed > 0;
    })(),
    `fine-tuning on WebGPU: the CPU's losses to 1e-3, the tuned networks agree, the weights changed: ${JSON.stringify(result.trainer)}`,
  ],
];
for (const [ok, what] of checks) console.log(`${ok ? "ok" : "not ok"} - ${what}`);
const failed = checks.filter(([ok]) => !ok).length;
console.log(`${checks.length - failed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
