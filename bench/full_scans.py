#!/usr/bin/env python3
"""Global registration of full scans: ModelNet OFF meshes against a full surface sample of
themselves moved by a known pose, written as a PLY without normals (no viewpoint: a merged
scan, a turntable capture). The case the LM-O frame does not cover: the target's normals
must be oriented without a camera, and ModelNet's meshes mix windings.

    python3 bench/full_scans.py --realreg target/release/realreg [--baseline OLD_BINARY]

Cases: 4 meshes × 3 angles × 2 places (near the origin, and 3 sizes down +z, where a camera
would be). Prints, per method, how many cases end under 5° of rotation error and the errors
themselves (degrees), for each binary side by side. Pure Python (no numpy); the targets go to a temporary folder.
"""

import argparse
import bisect
import json
import math
import os
import random
import subprocess
import sys
import tempfile

DATA = os.environ.get("REALREG_DATA", os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data"))
MESHES = [
    "modelnet_off_samples/dataset_samples/airplane/airplane_0003.off",
    "modelnet_off_samples/dataset_samples/bathtub/bathtub_0001.off",
    "modelnet_off_samples/dataset_samples/bed/bed_0001.off",
    "modelnet_off_samples/ModelNet10/bathtub/train/bathtub_0002.off",
]
ANGLES = [30.0, 100.0, 170.0]
METHODS = ["fgr", "ransac", "teaser", "ppf"]
SAMPLES = 20_000


def read_off(path):
    toks = open(path).read().split()
    # ModelNet's malformed header "OFF3514 3546 0" runs the counts into the keyword.
    if toks[0] == "OFF":
        toks = toks[1:]
    else:
        toks = [toks[0][3:]] + toks[1:]
    nv, nf = int(toks[0]), int(toks[1])
    i = 3
    verts = [tuple(map(float, toks[i + 3 * k : i + 3 * k + 3])) for k in range(nv)]
    i += 3 * nv
    faces = []
    for _ in range(nf):
        n = int(toks[i])
        idx = list(map(int, toks[i + 1 : i + 1 + n]))
        i += 1 + n
        faces += [(idx[0], idx[j], idx[j + 1]) for j in range(1, n - 1)]
    return verts, faces


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    return math.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)


def sample(verts, faces, n, seed):
    rnd = random.Random(seed)
    cum, total = [], 0.0
    for a, b, c in faces:
        total += norm(cross(sub(verts[b], verts[a]), sub(verts[c], verts[a]))) / 2
        cum.append(total)
    out = []
    for _ in range(n):
        k = min(bisect.bisect_left(cum, rnd.random() * total), len(faces) - 1)
        a, b, c = (verts[i] for i in faces[k])
        u, v = rnd.random(), rnd.random()
        if u + v > 1:
            u, v = 1 - u, 1 - v
        out.append(tuple(a[d] + u * (b[d] - a[d]) + v * (c[d] - a[d]) for d in range(3)))
    return out


def rotation(axis, deg):
    x, y, z = (c / norm(axis) for c in axis)
    th = math.radians(deg)
    c, s, C = math.cos(th), math.sin(th), 1 - math.cos(th)
    return [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]


def rot_err_deg(r, flat):
    tr = sum(r[i][j] * flat[3 * i + j] for i in range(3) for j in range(3))
    return math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1) / 2))))


def cases(tmp):
    rnd = random.Random(0)
    for mesh in MESHES:
        path = os.path.join(DATA, mesh)
        verts, faces = read_off(path)
        points = sample(verts, faces, SAMPLES, seed=1)
        size = max(norm(sub(p, points[0])) for p in points[::50])
        for angle, far in [(a, f) for f in (False, True) for a in ANGLES]:
            axis = (rnd.uniform(-1, 1), rnd.uniform(-1, 1), rnd.uniform(-1, 1))
            r = rotation(axis, angle)
            # Near the origin, or where a camera would see it from (3 sizes down +z).
            t = tuple(rnd.uniform(-0.5, 0.5) * size for _ in range(3))
            if far:
                t = (t[0], t[1], t[2] + 3 * size)
            moved = [tuple(sum(r[i][j] * p[j] for j in range(3)) + t[i] for i in range(3)) for p in points]
            where = "far" if far else "near"
            target = os.path.join(tmp, f"{os.path.basename(mesh)}_{angle:.0f}_{where}.ply")
            with open(target, "w") as f:
                f.write(f"ply\nformat ascii 1.0\nelement vertex {len(moved)}\n")
                f.write("property float x\nproperty float y\nproperty float z\nend_header\n")
                f.writelines(f"{q[0]!r} {q[1]!r} {q[2]!r}\n" for q in moved)
            yield f"{os.path.basename(mesh)[:-4]} {angle:.0f}° {where}", path, target, r


def run(binary, model, target, method):
    out = subprocess.run(
        [binary, "register", "--model", model, "--target", target, "--method", method, "--refine", "icp", "--json"],
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        return None, out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "failed"
    return json.loads(out.stdout.strip().splitlines()[-1]), None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--realreg", required=True)
    ap.add_argument("--baseline")
    a = ap.parse_args()
    binaries = [("baseline", a.baseline)] if a.baseline else []
    binaries.append(("realreg", a.realreg))
    with tempfile.TemporaryDirectory() as tmp:
        all_cases = list(cases(tmp))
        names = [c[0] for c in all_cases]
        print("cases: " + ", ".join(names))
        print("| method | binary | < 5° | rotation errors (°, in the cases' order) |")
        print("|---|---|---|---|")
        for method in METHODS:
            for label, binary in binaries:
                cells, ok = [], 0
                for _, model, target, r in all_cases:
                    res, err = run(binary, model, target, method)
                    if res is None:
                        cells.append("error")
                        print(f"  {method} {label} {os.path.basename(target)}: {err}", file=sys.stderr)
                        continue
                    e = rot_err_deg(r, res["cam_R_m2c"])
                    ok += e < 5.0
                    cells.append(f"{e:.1f}")
                print(f"| {method} + icp | {label} | {ok}/{len(all_cases)} | " + " ".join(cells) + " |")
                sys.stdout.flush()


if __name__ == "__main__":
    main()
