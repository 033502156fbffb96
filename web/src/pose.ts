// Small pose math for the demo (column-major 4×4, as the package returns them) and the
// errors the page shows: rotation and translation error, ADD / ADD-S against 0.1 × diameter.

export function transformPoint(m: ArrayLike<number>, x: number, y: number, z: number): [number, number, number] {
  return [m[0] * x + m[4] * y + m[8] * z + m[12], m[1] * x + m[5] * y + m[9] * z + m[13], m[2] * x + m[6] * y + m[10] * z + m[14]];
}

/** Angle of R_a⁻¹ R_b in degrees (atan2 form: exact near 0°, no clamp needed). */
export function rotationErrorDeg(a: ArrayLike<number>, b: ArrayLike<number>): number {
  // D = Aᵀ B on the 3×3 blocks; column-major: A[r][c] = a[c * 4 + r].
  const A = (r: number, c: number) => a[c * 4 + r];
  const B = (r: number, c: number) => b[c * 4 + r];
  const D = (r: number, c: number) => A(0, r) * B(0, c) + A(1, r) * B(1, c) + A(2, r) * B(2, c);
  const tr = D(0, 0) + D(1, 1) + D(2, 2);
  const s = Math.hypot(D(2, 1) - D(1, 2), D(0, 2) - D(2, 0), D(1, 0) - D(0, 1)) / 2;
  return (Math.atan2(s, (tr - 1) / 2) * 180) / Math.PI;
}

/** Every `stride`-th vertex, at most `max` of them. */
function subsample(v: Float32Array, max: number): Float32Array {
  const n = v.length / 3;
  const stride = Math.max(1, Math.ceil(n / max));
  const out = new Float32Array(3 * Math.ceil(n / stride));
  for (let i = 0, j = 0; i < n; i += stride, j++) out.set(v.subarray(3 * i, 3 * i + 3), 3 * j);
  return out;
}

/** ADD (mean distance of corresponding model points) or, for symmetric objects, ADD-S (mean
 * distance to the nearest posed model point), over at most 2,000 vertices. */
export function addError(vertices: Float32Array, est: ArrayLike<number>, gt: ArrayLike<number>, symmetric: boolean): number {
  const v = subsample(vertices, 2000);
  const n = v.length / 3;
  const pe = new Float32Array(v.length);
  const pg = new Float32Array(v.length);
  for (let i = 0; i < n; i++) {
    pe.set(transformPoint(est, v[3 * i], v[3 * i + 1], v[3 * i + 2]), 3 * i);
    pg.set(transformPoint(gt, v[3 * i], v[3 * i + 1], v[3 * i + 2]), 3 * i);
  }
  let sum = 0;
  for (let i = 0; i < n; i++) {
    if (!symmetric) {
      sum += Math.hypot(pe[3 * i] - pg[3 * i], pe[3 * i + 1] - pg[3 * i + 1], pe[3 * i + 2] - pg[3 * i + 2]);
      continue;
    }
    let best = Infinity;
    for (let j = 0; j < n; j++) {
      const d = (pe[3 * j] - pg[3 * i]) ** 2 + (pe[3 * j + 1] - pg[3 * i + 1]) ** 2 + (pe[3 * j + 2] - pg[3 * i + 2]) ** 2;
      if (d < best) best = d;
    }
    sum += Math.sqrt(best);
  }
  return sum / Math.max(n, 1);
}

/** Largest distance between two vertices (over at most 1,500 of them). */
export function diameterOf(vertices: Float32Array): number {
  const v = subsample(vertices, 1500);
  let d = 0;
  for (let i = 0; i < v.length; i += 3)
    for (let j = i + 3; j < v.length; j += 3) d = Math.max(d, Math.hypot(v[i] - v[j], v[i + 1] - v[j + 1], v[i + 2] - v[j + 2]));
  return d;
}

export function scaleMesh<T extends { vertices: Float32Array }>(mesh: T, s: number): T {
  return { ...mesh, vertices: mesh.vertices.map((x) => x * s) };
}

/** Identity rotation, the model's vertex centroid on the observation's centroid. */
export function centroidPose(vertices: Float32Array, points: Float32Array): Float32Array {
  const mean = (p: Float32Array) => {
    const c = [0, 0, 0];
    const n = p.length / 3;
    for (let i = 0; i < p.length; i++) c[i % 3] += p[i] / n;
    return c;
  };
  const [a, b] = [mean(vertices), mean(points)];
  return new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, b[0] - a[0], b[1] - a[1], b[2] - a[2], 1]);
}
