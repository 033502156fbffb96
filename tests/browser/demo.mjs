// End-to-end test of the browser demo (web/) in headless Chromium (TOOLCHAIN.md's flags:
// --enable-unsafe-webgpu, no --disable-gpu, page on http://127.0.0.1 → a SwiftShader adapter):
// the page loads with the WebGPU renderer active (or WebGL2 with the reason, where the WebGPU
// device is lost) and the 3D view drawing the observed points, RANSAC + ICP and BPNet + ICP register the
// default LM-O object on the CPU backend, a mesh + depth PNG + scene_camera.json uploaded
// through the file inputs register, a malformed file shows an error and the next run works,
// cancel works, and no request leaves 127.0.0.1. Screenshots go to out/demo/.
//   node tests/browser/demo.mjs      (needs web/dist: `npm run build` in web/, and chromium)
import { existsSync, mkdirSync, writeFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { createRequire } from "node:module";

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, "../..");
const web = path.join(root, "web");
const data = process.env.REALREG_DATA ?? path.resolve(root, "../shared/data");
const lmo = path.join(data, "bop_lmo_sample");
const chromium = process.env.CHROMIUM ?? "/usr/bin/chromium";
const out = path.join(root, "out/demo");
const fail = (m) => {
  console.error(`demo test: FAILED: ${m}`);
  process.exit(1);
};
if (!existsSync(chromium)) fail(`${chromium} is missing (scripts/setup installs Debian's chromium)`);
if (!existsSync(path.join(web, "dist/index.html"))) fail("web/dist is missing: npm run build in web/ (scripts/demo does it)");
if (!existsSync(lmo)) fail(`real-data directory ${lmo} is missing`);
mkdirSync(out, { recursive: true });

const { preview } = await import(path.join(web, "node_modules/vite/dist/node/index.js"));
const { chromium: pw } = createRequire(path.join(root, "pkg/package.json"))("playwright-core");
const server = await preview({ root: web, logLevel: "warn", preview: { port: 0, host: "127.0.0.1", strictPort: false } });
const port = server.httpServer.address().port;
const url = `http://127.0.0.1:${port}/`;
const browser = await pw.launch({
  executablePath: chromium,
  args: ["--headless=new", "--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--enable-unsafe-webgpu"],
});
const checks = [];
const check = (ok, what) => {
  checks.push([ok, what]);
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
};
const requests = [];
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  page.on("request", (r) => requests.push(r.url()));
  page.on("pageerror", (e) => console.log(`[page error] ${e.message}`));
  page.on("console", (m) => m.type() === "error" && console.log(`[page] ${m.text()}`));
  const status = () => page.textContent('[data-testid="status"]');
  const text = (id) => page.textContent(`[data-testid="${id}"]`);
  const waitStatus = async (re, timeout = 300_000) => {
    await page.waitForFunction((src) => new RegExp(src).test(document.querySelector('[data-testid="status"]').textContent), re.source, { timeout, polling: 100 });
    return status();
  };
  // A job's end: "<method>: done", "error" or "cancelled" — never a "running …" progress line.
  const ended = /^(?!running |fine-tuning)(.*: done|error|cancelled)$/;
  /** Runs the selected method; returns the status, the page's own run time and frame count. */
  const run = async (method) => {
    await page.selectOption('[data-testid="method"]', method);
    await page.selectOption('[data-testid="backend"]', "cpu");
    await page.evaluate(() => {
      window.__frames = 0;
      const tick = () => { window.__frames++; if (window.__counting) requestAnimationFrame(tick); };
      window.__counting = true;
      requestAnimationFrame(tick);
    });
    await page.click('[data-testid="run"]');
    const s = await waitStatus(ended);
    const [ms, frames] = await page.evaluate(() => { window.__counting = false; return [window.__lastRunMs, window.__frames]; });
    return { status: s, ms, frames, error: await text("error-message") };
  };

  await page.goto(url);
  await waitStatus(/^(ready|error)$/, 300_000);
  check((await status()) === "ready", `the page starts (status ${await status()}: ${await text("error-message")})`);
  // three.js renders with WebGPU. Headless Chromium's SwiftShader adapter renders but cannot
  // present to a WebGPU canvas, so there the view draws offscreen and copies each frame
  // (presentation "readback", said on the page); on a real GPU it presents directly.
  const renderer = await page.evaluate(() => window.__renderer);
  const presentation = await page.evaluate(() => window.__presentation);
  const note = await page.textContent("#renderer-note");
  check(renderer === "webgpu" && (presentation === "canvas" || /copied to the page/.test(note)),
    `three.js renders with WebGPU (${renderer}, ${presentation}: ${note})`);
  // The view is not black: the observed points of the default sample are drawn.
  await page.waitForTimeout(500);
  const lit = await page.evaluate(() => window.__litPixels());
  check(lit > 500, `the 3D view draws the observed points (${lit} point-coloured pixels)`);
  await page.screenshot({ path: path.join(out, "before.png") });

  const results = {};
  for (const method of ["ransac+icp", "bpnet+icp"]) {
    const r = await run(method);
    const rot = Number(await text("result-rotation-error-deg"));
    const tr = Number(await text("result-translation-error"));
    const ok = await text("result-add-ok");
    const pose = (await text("result-pose")).trim().split(/\s+/).map(Number);
    results[method] = { ...r, rot, tr, addOk: ok };
    check(r.status.endsWith("done"), `${method} on the default object: ${r.status} ${r.error} (${r.ms?.toFixed(0)} ms, ${r.frames} frames painted)`);
    check(Number.isFinite(rot) && Number.isFinite(tr) && (ok === "true" || ok === "false"), `${method} shows its errors: ${rot}° / ${tr} mm, ADD ok ${ok}`);
    check(pose.length === 16 && pose.every(Number.isFinite) && pose[15] === 1, `${method} shows a 4×4 pose`);
    check(r.frames > 3, `${method}: the page kept painting during the run (${r.frames} frames)`);
    const lines = await page.evaluate(() => window.__matchLines());
    if (method.startsWith("bpnet")) check(lines >= 3, `${method}: its kept matches are drawn as lines (${lines})`);
  }
  await page.screenshot({ path: path.join(out, "after.png") });

  // Upload a model, a depth PNG and a scene_camera.json through the file inputs.
  const upload = async (id, file) => {
    await page.evaluate(() => (document.querySelector('[data-testid="status"]').textContent = "uploading"));
    await page.setInputFiles(`[data-testid="${id}"]`, file);
    const s = await waitStatus(/(loaded|error)$/);
    const err = await page.textContent(`.error[data-for="${id}"]`);
    check(s.endsWith("loaded"), `${id} ← ${typeof file === "string" ? path.basename(file) : file.name}: ${s} ${err}`);
    return err;
  };
  await upload("model-file", path.join(lmo, "models/obj_000006.ply"));
  await upload("depth-file", path.join(lmo, "test/000002/depth/000003.png"));
  await upload("camera-file", path.join(lmo, "test/000002/scene_camera.json"));
  // No mask: the whole depth image is the observation; the run must complete on it.
  const up = await run("bpnet+icp");
  check(up.status.endsWith("done"), `registration of the uploaded files: ${up.status} ${up.error}`);

  // A malformed file: an error next to its input, and the next run still works.
  await page.evaluate(() => (document.querySelector('[data-testid="status"]').textContent = "uploading"));
  await page.setInputFiles('[data-testid="model-file"]', { name: "broken.ply", mimeType: "application/octet-stream", buffer: Buffer.from("ply\nformat ascii 1.0\nelement vertex 99999999999\nend_header\n1 2") });
  await waitStatus(/(loaded|error)$/);
  const fieldErr = await page.textContent('.error[data-for="model-file"]');
  check(/broken\.ply/.test(fieldErr) && fieldErr.length > 12, `a malformed PLY shows an error by its input: "${fieldErr.trim()}"`);
  await page.click("#load-sample");
  const reloaded = await waitStatus(/(sample loaded|error)$/);
  check(reloaded === "sample loaded", `the sample loads again: ${reloaded} ${await text("error-message")}`);
  const after = await run("ransac+icp");
  check(after.status.endsWith("done"), `the next run works after the error: ${after.status} ${after.error}`);

  // Cancel: BPNet + ICP, cancelled right away.
  await page.selectOption('[data-testid="method"]', "bpnet+icp");
  // Both clicks in one task: a software-rendered frame between two Playwright clicks can
  // outlast the whole run.
  await page.evaluate(() => {
    document.querySelector('[data-testid="run"]').click();
    document.querySelector('[data-testid="cancel"]').click();
  });
  const c = await waitStatus(ended);
  check(c === "cancelled", `cancel stops the run (${c})`);
  const again = await run("bpnet+icp");
  check(again.status.endsWith("done"), `a run after the cancel works: ${again.status}`);

  // The labelling flow: gizmo on, refine from the shown pose.
  await page.check("#gizmo");
  const refined = await run("icp");
  check(refined.status.endsWith("done"), `refine from the shown pose: ${refined.status}`);
  await page.screenshot({ path: path.join(out, "labelling.png") });

  // Fine-tuning on the loaded mesh (2 iterations), then the registration it triggers.
  await page.fill("#ft-iters", "2");
  await page.selectOption('[data-testid="method"]', "bpnet+icp");
  await page.click("#finetune");
  const ft = await waitStatus(ended);
  check(ft.endsWith("done"), `fine-tune 2 iterations, then register: ${ft} ${await text("error-message")}`);

  const foreign = requests.filter((u) => !u.startsWith(`http://127.0.0.1:${port}/`) && !u.startsWith("blob:") && !u.startsWith("data:"));
  check(foreign.length === 0, `no request leaves 127.0.0.1 (${requests.length} requests; foreign: ${foreign.join(", ") || "none"})`);
  writeFileSync(path.join(out, "results.json"), JSON.stringify({ results, requests: requests.length }, null, 1));
} finally {
  await browser.close();
  server.httpServer.close();
}
const failed = checks.filter(([ok]) => !ok);
if (failed.length) fail(`${failed.length} of ${checks.length} checks failed`);
console.log(`demo test: all ${checks.length} checks passed; screenshots in ${path.relative(root, out)}/`);
