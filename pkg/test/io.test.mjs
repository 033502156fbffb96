// Parsers, back-projection, masks and pose helpers of the built package, on the LM-O sample.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import {
  init,
  loadMesh,
  loadCloud,
  readDepthPng,
  readMaskPng,
  depthToPoints,
  sampleSurface,
  visibleMask,
  poseFromBop,
  poseToBop,
  RealregError,
} from "realreg";
import { DATA, lmoFile, lmoObject, expectCode } from "./lmo.mjs";

test("node needs no arguments to initialise (the package finds its own .wasm)", async () => {
  const raw = await init();
  assert.equal(typeof raw.loadMesh, "function");
});

test("loadMesh reads the LM-O PLY and the other formats", () => {
  const m = loadMesh(readFileSync(lmoFile("models/obj_000005.ply")), "ply");
  assert.equal(m.kind, "mesh");
  assert.ok(m.vertices instanceof Float32Array && m.triangles instanceof Uint32Array);
  assert.ok(m.vertices.length / 3 > 1000 && m.triangles.length % 3 === 0);
  const off = new TextEncoder().encode("OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 0 1 2\n");
  const o = loadMesh(off, "off");
  assert.deepEqual([o.vertices.length / 3, o.triangles.length / 3], [4, 3]);
  const obj = new TextEncoder().encode("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  assert.deepEqual(Array.from(loadMesh(obj.buffer, "obj").triangles), [0, 1, 2]);
  const stl = new TextEncoder().encode(
    "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n",
  );
  assert.equal(loadMesh(stl, "stl").triangles.length, 3);
});

test("loadCloud reads a PCD", () => {
  const xyz = loadCloud(readFileSync(`${DATA}/open3d_testdata/Feature/cloud_bin_0.pcd`), "pcd");
  assert.ok(xyz instanceof Float32Array && xyz.length > 3000 && xyz.length % 3 === 0);
});

test("depth PNG → visible mask → points on LM-O object 5 (scene 2, image 3)", () => {
  const o = lmoObject(5);
  assert.deepEqual([o.depth.width, o.depth.height], [640, 480]);
  assert.ok(o.depth.data instanceof Uint16Array);
  const visible = o.mask.reduce((a, b) => a + b, 0);
  assert.ok(visible > 3000 && visible < 20000, `visible pixels ${visible}`);
  // One point per visible pixel with a measurement, all near the GT translation (~965 mm).
  assert.ok(o.points.length / 3 > 3000 && o.points.length / 3 <= visible, `${o.points.length / 3} points`);
  let z = 0;
  for (let i = 2; i < o.points.length; i += 3) z += o.points[i];
  z /= o.points.length / 3;
  assert.ok(Math.abs(z - o.gt.cam_t_m2c[2]) < 100, `mean depth ${z}`);
  // Pixel (u, v) back-projects to ((u − cx) z / fx, (v − cy) z / fy, z).
  const wall = new Uint16Array(12).fill(1000);
  const K = [500, 0, 1.5, 0, 500, 1, 0, 0, 1];
  const pts = depthToPoints(wall, { width: 4, height: 3, K, depthScale: 0.001 });
  assert.equal(pts.length, 36);
  assert.deepEqual(Array.from(pts.slice(0, 3)).map((v) => +v.toFixed(6)), [-0.003, -0.002, 1]);
  // A mask restricts the pixels; a MaskImage works as well as its bytes.
  const mask = new Uint8Array(12);
  mask[11] = 1;
  assert.equal(depthToPoints({ width: 4, height: 3, data: wall }, { K, mask: { width: 4, height: 3, data: mask } }).length, 3);
});

test("readMaskPng decodes a mask PNG written by hand", () => {
  // The depth PNG is a valid 16-bit PNG: as a mask, non-zero depth = set.
  const m = readMaskPng(readFileSync(lmoFile("test/000002/depth/000003.png")));
  assert.deepEqual([m.width, m.height], [640, 480]);
  assert.ok(m.data instanceof Uint8Array && m.data.some((v) => v === 1));
});

test("sampleSurface is seeded and carries normals", () => {
  const m = loadMesh(readFileSync(lmoFile("models/obj_000005.ply")), "ply");
  const a = sampleSurface(m, 1000, 3);
  const b = sampleSurface(m, 1000, 3);
  assert.equal(a.points.length, 3000);
  assert.equal(a.normals.length, 3000);
  assert.deepEqual(a.points, b.points);
  assert.notDeepEqual(sampleSurface(m, 1000, 4).points, a.points);
});

test("poseFromBop / poseToBop: column-major 4×4 ⇄ BOP R (row-major) + t", () => {
  const R = [0, -1, 0, 1, 0, 0, 0, 0, 1];
  const m = poseFromBop(R, [10, 20, 30]);
  // Column-major: m[4] is R[0][1] (row 0, column 1) = −1; translation in m[12..15].
  assert.equal(m[4], -1);
  assert.equal(m[1], 1);
  assert.deepEqual(Array.from(m.slice(12)), [10, 20, 30, 1]);
  assert.deepEqual(poseToBop(m), { rotation: R, translation: [10, 20, 30] });
});

test("poseFromBop accepts BOP's rounded rotations (LM-O object 8) and returns a rotation", async () => {
  // Every object of the LM-O frame loads, its GT through poseFromBop and visibleMask (object
  // 8's stored rotation has det 1.0029, beyond the API's 1e-3 for poses).
  for (const obj of [1, 5, 6, 8, 9, 10, 11, 12]) {
    const o = lmoObject(obj);
    assert.ok(o.points.length > 0, `object ${obj}`);
    const m = o.gtPose;
    for (let i = 0; i < 3; i++)
      for (let j = 0; j < 3; j++) {
        const d = m[4 * i] * m[4 * j] + m[4 * i + 1] * m[4 * j + 1] + m[4 * i + 2] * m[4 * j + 2];
        assert.ok(Math.abs(d - (i === j ? 1 : 0)) < 1e-5, `object ${obj}: columns ${i}, ${j}: ${d}`);
      }
  }
  const scaled = [1.1, 0, 0, 0, 1.1, 0, 0, 0, 1.1];
  await expectCode(() => poseFromBop(scaled, [0, 0, 0]), "INVALID_INPUT");
});

test("bad input throws coded Errors, never a wasm trap", async () => {
  const K = [500, 0, 1.5, 0, 500, 1, 0, 0, 1];
  await expectCode(() => loadMesh(new Uint8Array(0), "ply"), "INVALID_FILE");
  await expectCode(() => loadMesh(new TextEncoder().encode("OFF\n99999999 1 0\n"), "off"), "INVALID_FILE");
  await expectCode(() => loadMesh(new Uint8Array(4), "gltf"), "INVALID_INPUT", /mesh format "gltf"/);
  await expectCode(() => loadMesh("not bytes", "ply"), "INVALID_INPUT");
  await expectCode(() => readDepthPng(new Uint8Array([1, 2, 3])), "INVALID_FILE");
  // Mismatched depth size, mask size, bad K, bad scale, unknown option.
  await expectCode(() => depthToPoints(new Uint16Array(11), { width: 4, height: 3, K }), "INVALID_INPUT", /4×3/);
  await expectCode(() => depthToPoints(new Uint16Array(12), { width: 4, height: 3, K, mask: new Uint8Array(5) }), "INVALID_INPUT", /mask/);
  await expectCode(() => depthToPoints(new Uint16Array(12), { width: 4, height: 3, K: [1, 2, 3] }), "INVALID_INPUT", /K/);
  await expectCode(() => depthToPoints(new Uint16Array(12), { width: 4, height: 3, K, depthScale: NaN }), "INVALID_INPUT");
  await expectCode(() => depthToPoints(new Uint16Array(12), { width: 4, height: 3, K, scale: 2 }), "INVALID_INPUT", /unknown field `scale`/);
  await expectCode(() => depthToPoints(new Uint16Array(12), { K }), "INVALID_INPUT", /width and height/);
  const m = loadMesh(new TextEncoder().encode("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "off");
  await expectCode(() => visibleMask(m, new Uint16Array(12), { width: 4, height: 3, K, cameraFromModel: new Float32Array(15) }), "INVALID_INPUT");
  await expectCode(() => sampleSurface({ kind: "mesh", vertices: new Float32Array(4), triangles: new Uint32Array(0) }), "INVALID_INPUT", /multiple of 3/);
  await expectCode(() => sampleSurface({ kind: "mesh", vertices: new Float32Array([0, 0, NaN]), triangles: new Uint32Array(0) }), "INVALID_INPUT", /non-finite/);
  const e = await expectCode(() => loadMesh(new Uint8Array(0), "ply"), "INVALID_FILE");
  assert.ok(e instanceof RealregError && e instanceof Error);
  // Still working after the errors.
  assert.equal(depthToPoints(new Uint16Array(12).fill(5), { width: 4, height: 3, K }).length, 36);
});
