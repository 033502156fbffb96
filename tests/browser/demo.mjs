// End-to-end test of the browser demo (web/) in headless Chromium (TOOLCHAIN.md's flags:
// --enable-unsafe-webgpu, no --disable-gpu, page on http://127.0.0.1 → a SwiftShader adapter):
// the page loads with the WebGPU renderer active (or WebGL2 with the reason, where the WebGPU
// device is lost) and the 3D view drawing the observed points, RANSAC + ICP and BPNet + ICP register the
// default LM-O object on the CPU backend, a mesh + depth PNG + scene_camera.json uploaded
// through the file inputs register, a malformed file shows an error and the next run works,
// cancel works, and no request leaves 127.0.0.1. The review's defects stay fixed: no page
// error (unhandled rejection) on load; a new model or cloud is scored against its own ground
// truth or none, never the previous object's; a sample picked during a run cancels it and
// the stale result is dropped, as is one whose inputs changed meanwhile; a failed run leaves
// no earlier result on screen; bad intrinsics and fine-tune iterations are refused naming the
// field; "image" re-selects camera and ground truth; a point cloud not seen from the origin
// is framed; the backend note gives the fallback's reason and says when fine-tuned weights are
// dropped; errors name files, not "<bytes>" or a DOMException's number; gizmo keys are not
// taken from form fields; the timings say where ICP ran; file inputs are reset by a sample
// load; TEASER++ / FGR carry a hint (FGR: usually no pose, TEASER++: a wrong one). Also: two
// sample picks during a run load the latest only; an uploaded model of a symmetric object
// is scored with ADD-S and its models_info.json diameter; a depth PNG of the user's drops the
// sample's ground truth (not the user's own scene_gt.json); an image the camera file lacks is
// refused; a refused scene_gt.json leaves its input empty; fine-tune works with "ICP from
// the current pose"; the overlay samples a mesh once, not on each redraw. A depth PNG of the
// user's with no camera file never runs on the sample's intrinsics unsaid: of the sample's
// size the form says they are the sample's (a camera file or a typed field takes that back),
// of another size they are cleared and a run is refused naming them until a camera JSON comes;
// re-picking the sample restores its own. A sample that fails to load is named by the error,
// and the selector goes back to the object that is loaded. Screenshots go to out/demo/.
//   node tests/browser/demo.mjs      (needs web/dist: `npm run build` in web/, and chromium)
import { existsSync, mkdirSync, readFileSync, writeFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { createRequire } from "node:module";
import { deflateSync, inflateSync } from "node:zlib";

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

/** CRC-32 (PNG's chunk checksum). */
const crc32 = (bytes) => {
  let c = ~0;
  for (const b of bytes) {
    c ^= b;
    for (let k = 0; k < 8; k++) c = (c >>> 1) ^ (0xedb88320 & -(c & 1));
  }
  return ~c >>> 0;
};
/** A non-interlaced PNG cut to its top `rows` rows: a scanline's filter reads only the rows
 * above it, so the filtered scanlines are kept as they are (a depth image of another size). */
function cropPng(png, rows) {
  const chunks = [];
  for (let o = 8; o < png.length; o += 12 + png.readUInt32BE(o))
    chunks.push([png.toString("latin1", o + 4, o + 8), png.subarray(o + 8, o + 8 + png.readUInt32BE(o))]);
  const ihdr = Buffer.from(chunks.find(([t]) => t === "IHDR")[1]);
  if (ihdr[8] !== 16 || ihdr[9] !== 0 || ihdr[12] !== 0) fail("cropPng: expected a 16-bit grey, non-interlaced PNG");
  const stride = 1 + 2 * ihdr.readUInt32BE(0);
  const raw = inflateSync(Buffer.concat(chunks.filter(([t]) => t === "IDAT").map(([, d]) => d)));
  ihdr.writeUInt32BE(rows, 4);
  const chunk = (type, data) => {
    const body = Buffer.concat([Buffer.from(type, "latin1"), data]);
    const len = Buffer.alloc(4), crc = Buffer.alloc(4);
    len.writeUInt32BE(data.length);
    crc.writeUInt32BE(crc32(body));
    return Buffer.concat([len, body, crc]);
  };
  return Buffer.concat([png.subarray(0, 8), chunk("IHDR", ihdr), chunk("IDAT", deflateSync(raw.subarray(0, rows * stride))), chunk("IEND", Buffer.alloc(0))]);
}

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
  // Uncaught exceptions and unhandled rejections alike.
  const pageErrors = [];
  page.on("pageerror", (e) => {
    pageErrors.push(e.message);
    console.log(`[page error] ${e.message}`);
  });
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
  check(pageErrors.length === 0, `no page error or unhandled rejection on load (${pageErrors.join(" | ") || "none"})`);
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
  const gtNote = await text("result-gt");
  check(/^object 5 in image 3/.test(gtNote), `the results say which ground truth they are against: "${gtNote}"`);
  // BPNet + ICP runs its ICP inside "verify" (part of "method"): the page says so instead of
  // a bare "refine 0".
  const timings = await text("result-timings");
  check(/verify \d+/.test(timings) && !/refine 0(?! \(the ICP ran in verify\))/.test(timings), `the timings show verify's time and where ICP ran: "${timings}"`);
  await page.screenshot({ path: path.join(out, "after.png") });

  /** Types `value` into a form field and commits it (blur: its "change" event, as a user's Tab). */
  const setField = async (sel, value) => {
    await page.fill(sel, value);
    await page.$eval(sel, (e) => e.blur());
  };

  // Upload a model, a depth PNG and a scene_camera.json through the file inputs.
  const upload = async (id, file, { fails = false } = {}) => {
    await page.evaluate(() => (document.querySelector('[data-testid="status"]').textContent = "uploading"));
    await page.setInputFiles(`[data-testid="${id}"]`, file);
    const s = await waitStatus(/(loaded|error)$/);
    const err = await page.textContent(`.error[data-for="${id}"]`);
    check(fails ? s === "error" : s.endsWith("loaded"), `${id} ← ${typeof file === "string" ? path.basename(file) : file.name}: ${s} ${err}`);
    return err;
  };
  await upload("model-file", path.join(lmo, "models/obj_000006.ply"));
  // Object 6 (from the BOP file name): its own ground truth, and object 5's mask is dropped.
  const modelNote = await text("model-note");
  check(/^object 6 in image 3/.test(await text("result-gt")) && /mask of object 5 .*dropped/.test(modelNote) && !(await text("result-pose")),
    `a new model takes its own object's ground truth, drops object 5's mask and the old pose: "${await text("result-gt")}"; "${modelNote}"`);
  await upload("depth-file", path.join(lmo, "test/000002/depth/000003.png"));
  // A depth PNG of the user's is not the sample's image 3: the sample's ground truth goes
  // (until the user's own scene_gt.json is loaded).
  const depthNote = await page.textContent('.note[data-for="depth-file"]');
  check(/^none loaded/.test(await text("result-gt")) && /ground truth/.test(depthNote),
    `an uploaded depth PNG drops the sample's ground truth: "${await text("result-gt")}"; "${depthNote}"`);
  // No camera file came with it, and it is the sample's size (640×480): the intrinsics stay
  // the sample's, and a visible note says so; a run still goes, the note beside it.
  const intrNote = '[data-testid="intrinsics-note"]';
  /** The note's text; null where the page has no such note (the check fails, not the test). */
  const intrinsicsNote = () => page.evaluate((sel) => document.querySelector(sel)?.textContent ?? null, intrNote);
  const sameNote = await intrinsicsNote();
  const sameFx = await page.inputValue("#fx");
  check((await page.isVisible(intrNote)) && /^Check the intrinsics: fx, fy, cx, cy and the depth scale are still the bundled sample's \(its 640×480 LM-O camera\)/.test(sameNote) && sameFx === "572.4114",
    `a depth PNG of the sample's size, with no camera file, keeps the sample's intrinsics (fx ${sameFx}) and says so: "${sameNote}"`);
  const withNote = await run("ransac+icp");
  check(withNote.status.endsWith("done") && (await page.isVisible(intrNote)), `a run still goes with the sample's intrinsics, the note visible: ${withNote.status} ${withNote.error}`);
  // A typed field is the user's (off the note); a camera file takes the note away.
  await setField("#fx", "572.5");
  const typedNote = await intrinsicsNote();
  await upload("camera-file", path.join(lmo, "test/000002/scene_camera.json"));
  const fileNote = await intrinsicsNote();
  check(/^Check the intrinsics: fy, cx, cy and the depth scale are still/.test(typedNote) && fileNote === "" && !(await page.isVisible(intrNote)) && (await page.inputValue("#fx")) === "572.4114",
    `typing fx takes it off the note ("${String(typedNote).slice(0, 60)}…"); the camera file clears the note ("${fileNote}")`);
  await upload("gt-file", path.join(lmo, "test/000002/scene_gt.json"));
  // The user's own scene_gt.json stays with a next depth PNG of theirs.
  // (Under another name: the input still holds the first file, and the same one again is no change.)
  await upload("depth-file", { name: "my_depth.png", mimeType: "image/png", buffer: readFileSync(path.join(lmo, "test/000002/depth/000003.png")) });
  check(/^object 6 in image 3/.test(await text("result-gt")), `an uploaded scene_gt.json stays with a new depth PNG: "${await text("result-gt")}"`);
  // No mask: the whole depth image is the observation; the run must complete on it.
  const up = await run("bpnet+icp");
  check(up.status.endsWith("done"), `registration of the uploaded files: ${up.status} ${up.error}`);
  check(/^object 6/.test(await text("result-gt")) && Number.isFinite(parseFloat(await text("result-rotation-error-deg"))),
    `the uploaded obj_000006.ply is scored against object 6: ${await text("result-rotation-error-deg")}° ("${await text("result-gt")}")`);
  // An uploaded model of a symmetric object (10, the egg box) is scored with ADD-S and its
  // models_info.json diameter, as the sample's object 10 is; object 6 again with plain ADD.
  await upload("model-file", path.join(lmo, "models/obj_000010.ply"));
  const sym10 = await page.evaluate(() => window.__scoring());
  const gt10 = await text("result-gt");
  await setField("#obj-id", "6");
  const sym6 = await page.evaluate(() => window.__scoring());
  check(sym10.symmetric && sym10.diameter === 164.628 && /^object 10 in image 3.*ADD-S/.test(gt10) && !sym6.symmetric && sym6.diameter === 154.546 && /^object 6 .*ADD\)/.test(await text("result-gt")),
    `an uploaded obj_000010.ply is scored as symmetric with its diameter: ${JSON.stringify(sym10)} "${gt10}"; object 6: ${JSON.stringify(sym6)}`);
  // A refused scene_gt.json (no entry for image 3): the input is emptied, the earlier ground
  // truth stays, and the error names the images the file has.
  const gtErr = (await upload("gt-file", { name: "other_gt.json", mimeType: "application/json", buffer: Buffer.from('{"7": [], "12": []}') }, { fails: true })).trim();
  const gtFiles = await page.$eval('[data-testid="gt-file"]', (e) => e.files.length);
  check(gtFiles === 0 && /no ground truth for image 3 .*has images 7, 12/.test(gtErr) && /^object 6 in image 3/.test(await text("result-gt")),
    `a refused scene_gt.json is not kept: ${gtFiles} file(s) in the input, "${gtErr}", "${await text("result-gt")}"`);
  // A mesh whose object is unknown: no ground-truth errors at all (not the first entry's).
  await upload("model-file", { name: "duck.ply", mimeType: "application/octet-stream", buffer: readFileSync(path.join(lmo, "models/obj_000006.ply")) });
  const unknown = await run("ransac+icp");
  const unknownErrs = [await text("result-rotation-error-deg"), await text("result-translation-error"), await text("result-add-ok")].join("");
  check(unknown.status.endsWith("done") && unknownErrs === "" && /no ground truth for this model/.test(await text("result-gt")),
    `a model of unknown object shows no ground-truth errors: ${unknown.status}, errors "${unknownErrs}", "${await text("result-gt")}"`);

  // Point clouds not seen from the origin: a model file, and an Open3D scan in metres. The
  // view frames them and sizes the points from their own spacing; the image's ground truth
  // does not score a cloud.
  for (const file of [path.join(lmo, "models/obj_000005.ply"), path.join(data, "open3d_testdata/Feature/cloud_bin_0.pcd")]) {
    await upload("cloud-file", file);
    await page.waitForTimeout(300);
    const o = await page.evaluate(() => window.__observed());
    const lit = await page.evaluate(() => window.__litPixels());
    check(o && o.inView > 0.95 && o.pointSize < o.radius / 20 && lit > 500 && /none loaded/.test(await text("result-gt")) && !(await text("result-pose")),
      `the cloud ${path.basename(file)} is framed (${(100 * o?.inView).toFixed(0)} % of its points in view, ${lit} lit pixels, points ${o?.pointSize.toPrecision(3)} for radius ${o?.radius.toPrecision(3)}), with no ground truth ("${await text("result-gt")}")`);
  }
  await page.screenshot({ path: path.join(out, "cloud.png") });

  // An RGB file that is not an image: the DOMException's name, not its numeric code.
  const rgbErr = (await upload("rgb-file", { name: "text.png", mimeType: "image/png", buffer: Buffer.from("not a png") }, { fails: true })).trim();
  check(/^text\.png: [A-Za-z]+Error: /.test(rgbErr) && !/: \d+:/.test(rgbErr), `a broken image is described by name and message: "${rgbErr}"`);

  // A malformed file: an error next to its input, and the next run still works.
  await page.evaluate(() => (document.querySelector('[data-testid="status"]').textContent = "uploading"));
  await page.setInputFiles('[data-testid="model-file"]', { name: "broken.ply", mimeType: "application/octet-stream", buffer: Buffer.from("ply\nformat ascii 1.0\nelement vertex 99999999999\nend_header\n1 2") });
  await waitStatus(/(loaded|error)$/);
  const fieldErr = await page.textContent('.error[data-for="model-file"]');
  check(/broken\.ply/.test(fieldErr) && fieldErr.length > 12, `a malformed PLY shows an error by its input: "${fieldErr.trim()}"`);
  await page.click("#load-sample");
  const reloaded = await waitStatus(/(sample loaded|error)$/);
  check(reloaded === "sample loaded", `the sample loads again: ${reloaded} ${await text("error-message")}`);
  const named = await page.evaluate(() => [...document.querySelectorAll('input[type="file"]')].filter((i) => i.files.length).map((i) => i.id));
  check(named.length === 0, `the sample load empties the file inputs it replaced (still set: ${named.join(", ") || "none"})`);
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
  // ICP from 128 start rotations runs in slices: the status counts the starts, and a cancel
  // in the middle of the stage stops it there (it used to wait for all 128).
  await page.selectOption('[data-testid="method"]', "icp-multistart");
  await page.click('[data-testid="run"]');
  const counting = await waitStatus(/of 128 ICP starts\)$|error$/, 120_000);
  const t0 = Date.now();
  await page.click('[data-testid="cancel"]');
  const mid = await waitStatus(ended);
  check(/running icp-multistart: method \(\d+ of 128 ICP starts\)/.test(counting) && mid === "cancelled",
    `multi-start ICP reports its starts ("${counting}") and a cancel mid-stage stops it (${mid}, ${Date.now() - t0} ms)`);

  // A failed run leaves no earlier result: fx set to -5 behind the form's back (no change
  // event), so only the run finds it, and names it.
  const fx = await page.inputValue("#fx");
  await page.evaluate(() => (document.getElementById("fx").value = "-5"));
  const bad = await run("ransac+icp");
  const leftover = await page.evaluate(() => [["rot-err", "pose", "timings", "fitness"].map((id) => document.getElementById(id).textContent).join(""),
    document.getElementById("progress").value, window.__overlayPosed]);
  check(bad.status === "error" && /^fx must be a positive number.*not -5$/.test(bad.error) && leftover[0] === "" && leftover[1] === 0 && leftover[2] === false,
    `a failed run names the bad field and clears the result, progress and overlay: "${bad.error}", left "${leftover[0]}", progress ${leftover[1]}, overlay posed ${leftover[2]}`);
  await setField("#fx", "");
  const fieldErrs = await text("intrinsics-error");
  await setField("#fx", fx);
  check(/^fx is empty/.test(fieldErrs) && (await text("intrinsics-error")) === "", `an empty fx is named by the form, not replaced by the camera file: "${fieldErrs}"`);
  await setField("#depth-scale", "0");
  const scaleRun = await run("ransac+icp");
  await setField("#depth-scale", "1");
  check(scaleRun.status === "error" && /^depth scale must be a positive number.*not 0$/.test(scaleRun.error), `depth scale 0 is refused by name: "${scaleRun.error}"`);

  // "image" re-selects the camera and the ground truth; one the camera file lacks is refused,
  // naming the images it has, and camera and ground truth stay those of the previous image.
  const fx3 = await page.inputValue("#fx");
  await setField("#im-id", "8");
  const gt8 = await text("result-gt");
  const cam8 = await page.evaluate(() => ["fx", "fy", "cx", "cy"].map((id) => document.getElementById(id).value).join(" "));
  await setField("#im-id", "99999");
  const gtKept = await text("result-gt");
  const imKept = await page.inputValue("#im-id");
  const camKept = await page.evaluate(() => ["fx", "fy", "cx", "cy"].map((id) => document.getElementById(id).value).join(" "));
  const imErr = (await page.textContent('.error[data-for="im-id"]')).trim();
  await setField("#im-id", "3");
  check(/^object 5 in image 8/.test(gt8) && /^object 5 in image 8/.test(gtKept) && imKept === "8" && camKept === cam8 &&
    /no camera for image 99999 .*has images 3, 8/.test(imErr) && /^object 5 in image 3/.test(await text("result-gt")) && (await page.inputValue("#fx")) === fx3,
    `"image" picks that image's camera and ground truth, and refuses one without a camera: "${gt8}"; 99999 → image ${imKept}, "${gtKept}", camera ${camKept === cam8 ? "kept" : "changed"}; "${imErr}"`);

  // A second Run during a run is refused; the message goes when the first one ends.
  const busy = await page.evaluate(() => {
    document.querySelector('[data-testid="run"]').click();
    document.querySelector('[data-testid="run"]').click();
    return document.querySelector('[data-testid="error-message"]').textContent;
  });
  const busyEnd = await waitStatus(ended);
  check(/a job is running/.test(busy) && busyEnd.endsWith("done") && (await text("error-message")) === "",
    `a refused second Run's message goes when the run ends: "${busy}" → "${await text("error-message")}" (${busyEnd})`);

  // New intrinsics during a run: its result is for the old observation and is dropped.
  await page.evaluate(() => {
    document.querySelector('[data-testid="run"]').click();
    document.getElementById("fx").dispatchEvent(new Event("change"));
  });
  const stale = await waitStatus(ended);
  check(stale === "error" && /changed during the run: its result was dropped/.test(await text("error-message")) && !(await text("result-pose")),
    `a result for inputs changed during the run is dropped: ${stale} "${await text("error-message")}"`);

  // Another sample object picked during a run: the run is cancelled, its result never drawn.
  await page.selectOption('[data-testid="method"]', "bpnet+icp");
  await page.evaluate(() => {
    document.querySelector('[data-testid="run"]').click();
    const sel = document.querySelector('[data-testid="object"]');
    sel.value = "6";
    sel.dispatchEvent(new Event("change"));
  });
  const switched = await waitStatus(/^(sample loaded|error)$/);
  await page.waitForTimeout(1000);
  check(switched === "sample loaded" && (await status()) === "sample loaded" && /^object 6 in image 3/.test(await text("result-gt")) && !(await text("result-pose")) && !(await text("result-rotation-error-deg")),
    `picking object 6 during a run cancels it and drops its result: ${await status()}, "${await text("result-gt")}", pose "${await text("result-pose")}"`);
  // Two objects picked during one run: only the latest loads, and the selector agrees.
  await page.evaluate(() => {
    document.querySelector('[data-testid="run"]').click();
    const sel = document.querySelector('[data-testid="object"]');
    for (const o of ["8", "9"]) {
      sel.value = o;
      sel.dispatchEvent(new Event("change"));
    }
  });
  const twice = await waitStatus(/^(sample loaded|error)$/);
  await page.waitForTimeout(1000);
  const picked = [await page.inputValue('[data-testid="object"]'), await page.inputValue("#obj-id"), await text("result-gt"), await text("error-message")];
  check(twice === "sample loaded" && picked[0] === "9" && picked[1] === "9" && /^object 9 in image 3/.test(picked[2]) && picked[3] === "",
    `two picks during a run load the latest: ${twice}, selector ${picked[0]}, object id ${picked[1]}, "${picked[2]}", error "${picked[3]}"`);

  // A sample that fails to load (its model answers 404): the error names the object, and the
  // selector goes back to the object that is loaded (9), not the one that failed.
  const model12 = "**/sample/models/obj_000012.ply";
  await page.route(model12, (r) => r.fulfill({ status: 404, contentType: "text/plain", body: "not found" }));
  await page.evaluate(() => (document.querySelector('[data-testid="status"]').textContent = "picking"));
  await page.selectOption('[data-testid="object"]', "12");
  const failedLoad = await waitStatus(/^(sample loaded|error)$/);
  const failedPick = [await page.inputValue('[data-testid="object"]'), await page.inputValue("#obj-id"), await text("result-gt"), await text("error-message")];
  await page.unroute(model12);
  check(failedLoad === "error" && failedPick[0] === "9" && failedPick[1] === "9" && /^object 9 in image 3/.test(failedPick[2]) &&
    /sample object 12 could not be loaded: .*obj_000012\.ply: HTTP 404/.test(failedPick[3]),
    `a failed sample load names the object and the selector shows the loaded one: ${failedLoad}, selector ${failedPick[0]}, object id ${failedPick[1]}, "${failedPick[2]}", "${failedPick[3]}"`);

  // A depth PNG of another size than the sample's (its top 400 rows), with no camera file:
  // the sample's intrinsics are cleared, the view drops the old points, and a run is refused
  // naming the fields; with a camera JSON (a dataset camera.json) it runs.
  const intr = () => page.evaluate(() => ["fx", "fy", "cx", "cy", "depth-scale"].map((id) => document.getElementById(id).value).join(","));
  await upload("depth-file", { name: "cropped_640x400.png", mimeType: "image/png", buffer: cropPng(readFileSync(path.join(lmo, "test/000002/depth/000003.png")), 400) });
  const clearedNote = await page.textContent('.note[data-for="depth-file"]');
  const clearedFields = await intr();
  const clearedView = await page.evaluate(() => window.__observed());
  const clearedErr = await text("intrinsics-error");
  const refused = await run("ransac+icp");
  check(refused.status === "error" && /^the camera intrinsics are missing: enter fx, fy, cx, cy and the depth scale, or load a camera JSON/.test(refused.error) &&
    /^the camera intrinsics are missing: enter fx/.test(clearedErr) && clearedFields === ",,,," && clearedView === null &&
    /640×400, not the sample camera's 640×480: the sample's fx, fy, cx, cy and the depth scale were cleared/.test(clearedNote) && !(await text("result-pose")),
    `a depth PNG of another size clears the sample's intrinsics ("${clearedFields}", view ${clearedView ? "kept" : "cleared"}) and the run is refused naming them: ${refused.status} "${refused.error}"; "${clearedNote}"`);
  await upload("camera-file", { name: "camera.json", mimeType: "application/json", buffer: Buffer.from(JSON.stringify({ fx: 572.4114, fy: 573.57043, cx: 325.2611, cy: 242.04899, depth_scale: 1 })) });
  const croppedRun = await run("bpnet+icp");
  const croppedPose = (await text("result-pose")).trim().split(/\s+/).map(Number);
  check(croppedRun.status.endsWith("done") && croppedPose.length === 16 && croppedPose.every(Number.isFinite) && (await text("intrinsics-error")) === "" && (await intrinsicsNote()) === "" && (await page.evaluate(() => window.__observed())) !== null,
    `after a camera JSON the 640×400 depth PNG registers: ${croppedRun.status} ${croppedRun.error} (intrinsics ${await intr()})`);
  // Re-picking the sample restores its own intrinsics, and no note is left.
  await page.selectOption('[data-testid="object"]', "5");
  await waitStatus(/^(sample loaded|error)$/);
  const samplings0 = await page.evaluate(() => window.__overlaySamplings ?? 0);
  const restored = await intr();
  check(restored === "572.4114,573.57043,325.2611,242.04899,1" && (await intrinsicsNote()) === "" && (await page.textContent('.note[data-for="depth-file"]')) === "" && (await text("error-message")) === "",
    `re-picking the sample restores its intrinsics (${restored}) and clears the notes`);

  // TEASER++ and FGR carry the hint that they are weak on this frame.
  await page.selectOption('[data-testid="method"]', "teaser+icp");
  const hint = await text("method-note");
  const optionText = await page.textContent('option[value="fgr+icp"]');
  check(/few objects/.test(hint) && /weak/.test(optionText), `TEASER++ / FGR are marked weak on the sample: "${optionText}"; "${hint.slice(0, 60)}…"`);
  // How each fails there: FGR with an error (no pose), TEASER++ with a wrong pose.
  await page.selectOption('[data-testid="method"]', "fgr+icp");
  const fgrHint = await text("method-note");
  check(/FGR usually finds no pose.*FGR found no pose.*not a wrong pose/.test(fgrHint) && /TEASER\+\+ usually returns a pose, a wrong one/.test(fgrHint) && /no pose/.test(optionText),
    `the FGR / TEASER++ note says FGR usually ends with no pose, TEASER++ with a wrong one: "${fgrHint.slice(fgrHint.indexOf("FGR usually"), fgrHint.indexOf("BPNet, PPF"))}"`);

  // The labelling flow: gizmo on, refine from the shown pose.
  await page.selectOption('[data-testid="method"]', "bpnet+icp");
  const seeded = await run("bpnet+icp");
  check(seeded.status.endsWith("done"), `a pose to label from: ${seeded.status}`);
  await page.check("#gizmo");
  // r / t switch the gizmo's mode, but not while typing into a form field.
  await page.evaluate(() => document.activeElement?.blur());
  await page.keyboard.press("r");
  const rotate = await page.evaluate(() => window.__gizmoMode());
  await page.focus("#obj-id");
  await page.keyboard.press("t");
  const typed = await page.evaluate(() => window.__gizmoMode());
  await page.evaluate(() => document.activeElement?.blur());
  await page.keyboard.press("t");
  const translate = await page.evaluate(() => window.__gizmoMode());
  check(rotate === "rotate" && typed === "rotate" && translate === "translate", `gizmo keys are ignored in form fields: r → ${rotate}, t in a field → ${typed}, t → ${translate}`);
  const refined = await run("icp");
  check(refined.status.endsWith("done"), `refine from the shown pose: ${refined.status}`);
  // The overlay's surface samples do not depend on the pose: redraws at a new pose (as each
  // gizmo event makes) reuse them; the mesh was sampled once since the sample load.
  for (let i = 0; i < 3; i++) await page.$eval("#obj-id", (e) => e.dispatchEvent(new Event("change")));
  const samplings = (await page.evaluate(() => window.__overlaySamplings ?? 0)) - samplings0;
  const posed = await page.evaluate(() => window.__overlayPosed);
  check(samplings === 1 && posed, `the overlay samples the mesh once, not on each redraw: ${samplings} sampling(s) over 2 runs, the gizmo and 3 redraws, overlay posed ${posed}`);
  await page.screenshot({ path: path.join(out, "labelling.png") });

  // Fine-tuning: 0 iterations are refused, not made 20.
  await page.fill("#ft-iters", "0");
  await page.click("#finetune");
  const ft0 = await waitStatus(ended);
  check(ft0 === "error" && /^fine-tune iterations must be a whole number from 1 to 500, not 0$/.test(await text("error-message")),
    `0 fine-tune iterations are refused: ${ft0} "${await text("error-message")}"`);
  // Fine-tuning on the loaded mesh (2 iterations), then the registration it triggers.
  await page.fill("#ft-iters", "2");
  await page.selectOption('[data-testid="method"]', "bpnet+icp");
  await page.click("#finetune");
  const ft = await waitStatus(ended);
  check(ft.endsWith("done"), `fine-tune 2 iterations, then register: ${ft} ${await text("error-message")}`);
  // With "ICP from the current pose" the registration after fine-tuning refines the pose
  // shown when the fine-tune started (the training clears the result on the way).
  await page.fill("#ft-iters", "1");
  await page.selectOption('[data-testid="method"]', "icp");
  await page.click("#finetune");
  const ftIcp = await waitStatus(ended);
  const ftPose = (await text("result-pose")).trim().split(/\s+/).map(Number);
  check(ftIcp === "icp: done" && ftPose.length === 16 && ftPose.every(Number.isFinite),
    `fine-tune, then ICP from the current pose: ${ftIcp} ${await text("error-message")}`);

  // Another backend means a new worker with the bundled weights: the note says so before
  // and after; a WebGPU fallback gives the package's reason; back on the CPU it goes.
  // (RANSAC: where WebGPU does start, BPNet on a software adapter would take long.)
  await page.selectOption('[data-testid="method"]', "ransac+icp");
  await page.selectOption('[data-testid="backend"]', "webgpu");
  const warned = await text("backend-note");
  await page.click('[data-testid="run"]');
  const onGpu = await waitStatus(ended);
  const gpuNote = await text("backend-note");
  const fellBack = /did not start/.test(gpuNote);
  await page.selectOption('[data-testid="backend"]', "cpu");
  const cpuNote = await text("backend-note");
  check(/fine-tuned weights will be dropped/.test(warned) && onGpu.endsWith("done") && /fine-tuned weights of the previous backend were dropped/.test(gpuNote) &&
    (!fellBack || /did not start \(.{8,}\); running on cpu/.test(gpuNote)) && !/did not start|dropped/.test(cpuNote),
    `switching backend: "${warned}" → ${onGpu}, "${gpuNote}" → back on cpu "${cpuNote}"`);

  check(pageErrors.length === 0, `no page error or unhandled rejection during the test (${pageErrors.join(" | ") || "none"})`);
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
