#!/usr/bin/env python3
"""The PPF peer benchmark: realreg's `--method ppf` next to OpenCV's `cv2.ppf_match_3d`
(Drost's PPF detector of opencv-contrib) on one BOP frame, every annotated object.

Run it with bench/.venv/bin/python (bench/setup-peers); bench/ppf drives it:

    ppf_peer.py opencv --root R --scene S --im I --out DIR [--repeat N] [--top 8]
                       [--scene-normals pca|opencv]
        prepares each object's clouds the realreg way (peers.py's functions; see below),
        writes them to DIR/objN.model.ply / DIR/objN.scene.ply (mm, with normals), runs
        OpenCV and writes one JSON line per object to DIR/opencv.jsonl.
    ppf_peer.py table --root R --scene S --im I --out DIR --realreg EVAL.json
                      [--realreg-bench BENCH.txt] [--pick votes|residual] [--json OUT]
        scores realreg's `eval bop --json` poses, OpenCV's poses and (where present) realreg
        `register` on DIR's clouds (DIR/objN.same.json) with ONE function and prints the
        Markdown table.

Inputs (both sides, as in bench/classical case iii): the model is a 50,000-point
area-weighted surface sample of models/obj_N.ply with face normals (realreg:
register/cli.rs MODEL_SAMPLES, seed 0; here Open3D's sample_points_uniformly, seeded: the same
distribution, not the same points), the scene the depth image back-projected inside the
visible mask estimated from the GT pose (bop19, delta 15 mm; realreg renders it with its
z-buffer, peers.py with Open3D ray casting). Both are voxel-downsampled at 0.03 x the model
sample's diameter on an origin-anchored grid (realreg's `eval bop` default voxel); the model
keeps its voxel-averaged face normals, the scene gets PCA normals over 30 neighbours oriented
toward the camera (realreg's register/prepare.rs), or with --scene-normals opencv
cv2.ppf_match_3d.computeNormalsPC3d(30 neighbours, flipped toward the camera origin).

OpenCV: PPF3DDetector(relativeSamplingStep=0.05, relativeDistanceStep=0.05, numAngles=30),
trainModel(voxel model, Nx6 float32), match(voxel scene, relativeSceneSampleStep=0.5 (every
2nd sampled scene point is a reference, as realreg's reference stride 2),
relativeSceneDistance=0.05): the clouds realreg's PPF gets. Then, as the OpenCV sample
(samples/ppf_load_match.cpp), ICP(100 iterations, tolerance 0.005, rejection scale 2.5,
8 levels).registerModelToScene(model, scene, the top --top results by votes), twice from the
same results: on the dense clouds (the 50,000-point model sample with its face normals and
every masked depth point with PCA normals; the main column) and on the voxel clouds (its own
column: OpenCV's 8-level ICP runs out of points on them and diverges). The pose reported is the
ICP'd most-voted result (--pick votes, OpenCV's order) or the one with the lowest ICP residual
(--pick residual); the table gives the other's count too, and the most-voted result before ICP
("voting alone"). cv2.setNumThreads(1) and OMP_NUM_THREADS=1; each call's CPU time is kept.

Notes on OpenCV 4.x's detector (opencv_contrib modules/surface_matching): its "diameter" is the
model's bounding-box diagonal (realreg: the largest point distance), the distance step is
relativeSamplingStep x that diagonal (relativeDistanceStep is stored but unused), sampling is
a grid of 1 / step cells along each axis of the cloud's own bounding box (the scene's too, so
the scene cells follow the visible part's extent), and the pose clustering's thresholds
default to relativeSamplingStep as an absolute distance and 360 / angle_step (in radians) as
an angle, i.e. next to no clustering; setSearchParams is not in the Python bindings.

Scoring (one function for every pose: peers.gt_errors): ADD, ADD-S for objects with
symmetries in models_info.json, on the models_eval vertices, against 0.1 x the models_info
diameter; rotation error after projecting both rotations onto SO(3); translation error in mm.
"""

import argparse
import json
import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import peers  # noqa: E402

o3d = peers.o3d
MODEL_SAMPLES = 50_000
VOXEL_FRACTION = 0.03
NORMAL_KNN = 30


def frame_objects(root, scene, im):
    with open(os.path.join(root, "test", f"{scene:06d}", "scene_gt.json")) as f:
        return [g["obj_id"] for g in json.load(f)[str(im)]]


def gt_pose(root, scene, im, obj):
    with open(os.path.join(root, "test", f"{scene:06d}", "scene_gt.json")) as f:
        g = next(o for o in json.load(f)[str(im)] if o["obj_id"] == obj)
    return peers.pose_matrix(g["cam_R_m2c"], g["cam_t_m2c"])


def prepare(root, scene, im, obj, seed=0):
    """realreg's prepared clouds (see the module docs): model and scene, points and normals."""
    mp, mn, _ = peers.load_model(os.path.join(root, "models", f"obj_{obj:06d}.ply"),
                                 f"sample:{MODEL_SAMPLES}", seed)
    tp, _, mask = peers.bop_target(root, scene, im, obj)
    diam = peers.diameter(mp)
    voxel = VOXEL_FRACTION * diam
    m, m_n = peers.voxel_downsample(mp, mn, voxel)
    t, _ = peers.voxel_downsample(tp, None, voxel)
    t_n = np.asarray(peers.make_pcd(t, None, NORMAL_KNN, "target").normals)
    return {"model": m, "model_n": m_n, "scene": t, "scene_n": t_n, "voxel": voxel,
            "sample_diameter": diam, "mask": mask, "masked_points": len(tp)}


def write_ply(path, pts, nrm):
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(pts)))
    pc.normals = o3d.utility.Vector3dVector(np.ascontiguousarray(nrm))
    o3d.io.write_point_cloud(path, pc, write_ascii=False)


def timed(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, (time.perf_counter() - w0) * 1e3, (time.process_time() - c0) * 1e3


def bbox_sampled(pc, step):
    """How many points OpenCV's samplePCByQuantization keeps (trainModel / match call it with
    the cloud's own bounding box)."""
    import cv2
    lo, hi = pc[:, :3].min(0), pc[:, :3].max(0)
    s = cv2.ppf_match_3d.samplePCByQuantization(
        pc, (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])),
        (float(lo[2]), float(hi[2])), step, 0)
    return int(s.shape[0])


def dense_clouds(root, scene, im, obj, seed=0):
    """The clouds before realreg's voxels: the 50,000-point model sample with its face normals
    and every masked depth point, with PCA normals (30 neighbours) toward the camera."""
    mp, mn, _ = peers.load_model(os.path.join(root, "models", f"obj_{obj:06d}.ply"),
                                 f"sample:{MODEL_SAMPLES}", seed)
    tp, _, _ = peers.bop_target(root, scene, im, obj)
    return mp, mn, tp, np.asarray(peers.make_pcd(tp, None, NORMAL_KNN, "target").normals)


def clone_poses(ppf3d, poses):
    out = []
    for r in poses:
        q = ppf3d.Pose3D(r.alpha, r.modelIndex, r.numVotes)
        q.updatePose(np.asarray(r.pose, float))
        out.append(q)
    return out


def pose_rows(poses):
    return [{"votes": int(r.numVotes), "residual": float(r.residual),
             "matrix": np.asarray(r.pose, float).reshape(-1).tolist()} for r in poses]


def run_opencv(args):
    import cv2
    cv2.setNumThreads(1)
    ppf3d = cv2.ppf_match_3d
    os.makedirs(args.out, exist_ok=True)
    objs = [int(o) for o in args.objs.split(",")] if args.objs else frame_objects(
        args.root, args.scene, args.im)
    out = open(os.path.join(args.out, "opencv.jsonl"), "w")

    def with_normals(pts, nrm):
        if args.scene_normals == "opencv":
            _, pc = ppf3d.computeNormalsPC3d(np.ascontiguousarray(pts, np.float32), NORMAL_KNN,
                                             True, (0.0, 0.0, 0.0))
            return np.ascontiguousarray(pc, np.float32)
        return np.hstack([pts, nrm]).astype(np.float32)

    for obj in objs:
        p = prepare(args.root, args.scene, args.im, obj)
        M = np.hstack([p["model"], p["model_n"]]).astype(np.float32)
        S = with_normals(p["scene"], p["scene_n"])
        write_ply(os.path.join(args.out, f"obj{obj}.model.ply"), p["model"], p["model_n"])
        write_ply(os.path.join(args.out, f"obj{obj}.scene.ply"), S[:, :3].astype(float),
                  S[:, 3:].astype(float))
        dmp, dmn, dtp, dtn = dense_clouds(args.root, args.scene, args.im, obj)
        Md = np.hstack([dmp, dmn]).astype(np.float32)
        Sd = with_normals(dtp, dtn)
        det = ppf3d.PPF3DDetector(0.05, 0.05, 30)
        _, train_ms, train_cpu = timed(lambda: det.trainModel(M))
        t = {k: [] for k in ("match", "match_cpu", "icp", "icp_cpu", "icp_vox", "icp_vox_cpu")}
        for _ in range(max(1, args.repeat)):
            res, w, c = timed(lambda: det.match(S, 0.5, 0.05))
            t["match"].append(w)
            t["match_cpu"].append(c)
            voted = pose_rows(res[:args.top])
            # ICP as the OpenCV sample, from the same top results, on the dense clouds and on
            # the voxel clouds the voting saw (registerModelToScene moves the poses in place).
            top = clone_poses(ppf3d, res[:args.top])
            (_, dense), w, c = timed(
                lambda: ppf3d.ICP(100, 0.005, 2.5, 8).registerModelToScene(Md, Sd, top))
            t["icp"].append(w)
            t["icp_cpu"].append(c)
            top = clone_poses(ppf3d, res[:args.top])
            (_, vox), w, c = timed(
                lambda: ppf3d.ICP(100, 0.005, 2.5, 8).registerModelToScene(M, S, top))
            t["icp_vox"].append(w)
            t["icp_vox_cpu"].append(c)
        med = {k: statistics.median(v) for k, v in t.items()}
        row = {
            "obj": obj, "model_points": len(M), "scene_points": len(S),
            "dense_model_points": len(Md), "dense_scene_points": len(Sd), "voxel": p["voxel"],
            "sample_diameter": p["sample_diameter"], "mask": p["mask"],
            "scene_normals": args.scene_normals,
            "model_bbox_diagonal": float(np.linalg.norm(M[:, :3].max(0) - M[:, :3].min(0))),
            "model_sampled": bbox_sampled(M, 0.05), "scene_sampled": bbox_sampled(S, 0.05),
            "results": len(res), "train_ms": train_ms, "train_cpu_ms": train_cpu,
            "match_ms": med["match"], "match_cpu_ms": med["match_cpu"],
            "icp_ms": med["icp"], "icp_cpu_ms": med["icp_cpu"],
            "icp_voxel_ms": med["icp_vox"], "icp_voxel_cpu_ms": med["icp_vox_cpu"],
            "times_ms": t, "voted": voted, "icp_dense": pose_rows(dense),
            "icp_voxel": pose_rows(vox), "opencv": cv2.__version__,
        }
        out.write(json.dumps(row) + "\n")
        out.flush()
        print(f"ppf_peer: obj {obj}: model {len(M)} -> {row['model_sampled']} sampled, scene "
              f"{len(S)} -> {row['scene_sampled']}; train {train_ms:.0f} ms, match "
              f"{row['match_ms']:.0f} ms, ICP {row['icp_ms']:.0f} ms (dense {len(Md)} / "
              f"{len(Sd)} points), {row['icp_voxel_ms']:.0f} ms (voxel clouds)", file=sys.stderr)
    return 0


# --------------------------------------------------------------------------------- table


def load_realreg_eval(path):
    with open(path) as f:
        d = json.load(f)
    return {i["obj_id"]: i for i in d["instances"]}, d


def load_realreg_bench(path):
    """`realreg bench ppf` rows: obj -> (table ms, match ms)."""
    rows = {}
    if not path or not os.path.exists(path):
        return rows
    for line in open(path):
        f = line.split()
        if len(f) >= 6 and f[0].isdigit():
            rows[int(f[0])] = (float(f[4]), float(f[5]))
    return rows


def load_register(path):
    if not os.path.exists(path):
        return None
    txt = [ln for ln in open(path).read().splitlines() if ln.strip().startswith("{")]
    if not txt:
        return None
    return json.loads(txt[-1])


def pick(cands, how):
    """Index of the reported candidate: the most-voted (OpenCV's order) or the lowest ICP
    residual (OpenCV's ICP reports 9999999999 where it ran out of correspondences)."""
    if how == "votes":
        return 0
    return min(range(len(cands)), key=lambda i: cands[i]["residual"])


def run_table(args):
    rr, rr_all = load_realreg_eval(args.realreg)
    bench = load_realreg_bench(args.realreg_bench)
    cv = {}
    for line in open(os.path.join(args.out, "opencv.jsonl")):
        r = json.loads(line)
        cv[r["obj"]] = r
    objs = sorted(set(rr) | set(cv))
    mark = lambda ok: "✓" if ok else "✗"  # noqa: E731
    f1 = lambda x: "–" if x is None else f"{x:.1f}"  # noqa: E731
    f0 = lambda x: "–" if x is None else f"{x:.0f}"  # noqa: E731
    short = lambda s: f"{mark(s['correct'])} {f1(s['rot_err_deg'])}° / {f1(s['trans_err'])} mm"  # noqa: E731
    have_same = any(os.path.exists(os.path.join(args.out, f"obj{o}.same.json")) for o in objs)
    have_bench = bool(bench)
    other = "residual" if args.pick == "votes" else "votes"

    hdr = ["object", "realreg ppf", "rot °", "trans mm",
           "ms" + (" (table + match)" if have_bench else ""),
           "OpenCV PPF + ICP", "rot °", "trans mm", "train ms", "match ms", "ICP ms",
           "OpenCV voting alone", "OpenCV + ICP on the voxel clouds"]
    if have_same:
        hdr += ["realreg on OpenCV's voxel clouds"]
    lines = ["| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    tot = {k: 0 for k in ("rr", "cv", "cv_other", "voted", "vox", "vox_other", "same")}
    tms = {k: [] for k in ("rr", "tab", "mat", "train", "match", "icp", "icp_vox", "same")}
    scored = []

    def add(obj, impl, s, **kw):
        scored.append({"obj": obj, "impl": impl, **s, **kw})

    for obj in objs:
        gt = gt_pose(args.root, args.scene, args.im, obj)
        ev, diam, sym = peers.bop_eval_model(args.root, obj)
        score = lambda m: peers.gt_errors(np.asarray(m, float).reshape(4, 4), gt, ev, diam, sym)  # noqa: E731
        row = [f"{obj}" + (" (ADD-S)" if sym else "")]
        r = rr.get(obj)
        if r is None or r.get("error") or not r.get("cam_R_m2c"):
            row += [f"failed: {r.get('error') if r else 'missing'}", "", "", ""]
        else:
            s = score(peers.pose_matrix(r["cam_R_m2c"], r["cam_t_m2c"]))
            tot["rr"] += s["correct"]
            tms["rr"].append(r["time_ms"])
            ms = f0(r["time_ms"])
            if obj in bench:
                tab, mat = bench[obj]
                tms["tab"].append(tab)
                tms["mat"].append(mat)
                ms += f" ({f0(tab)} + {f0(mat)})"
            own = "" if bool(r.get("add_ok")) == s["correct"] else f" (own: {mark(r.get('add_ok'))})"
            row += [mark(s["correct"]) + own, f1(s["rot_err_deg"]), f1(s["trans_err"]), ms]
            add(obj, "realreg ppf", s, time_ms=r["time_ms"])
        c = cv.get(obj)
        if c is None or not c["icp_dense"]:
            row += ["missing" if c is None else "no result"] + [""] * 7
        else:
            i, j = pick(c["icp_dense"], args.pick), pick(c["icp_dense"], other)
            s = score(c["icp_dense"][i]["matrix"])
            so = score(c["icp_dense"][j]["matrix"])
            sv = score(c["voted"][0]["matrix"])
            k, ko = pick(c["icp_voxel"], args.pick), pick(c["icp_voxel"], other)
            sx = score(c["icp_voxel"][k]["matrix"])
            sxo = score(c["icp_voxel"][ko]["matrix"])
            tot["cv"] += s["correct"]
            tot["cv_other"] += so["correct"]
            tot["voted"] += sv["correct"]
            tot["vox"] += sx["correct"]
            tot["vox_other"] += sxo["correct"]
            for key in ("train", "match", "icp", "icp_vox"):
                tms[key].append(c[("icp_voxel" if key == "icp_vox" else key) + "_ms"])
            row += [mark(s["correct"]) + (f" (#{i + 1})" if args.pick == "residual" else ""),
                    f1(s["rot_err_deg"]), f1(s["trans_err"]), f0(c["train_ms"]),
                    f0(c["match_ms"]), f0(c["icp_ms"]), short(sv), short(sx)]
            add(obj, f"opencv ppf + icp dense ({args.pick})", s, train_ms=c["train_ms"],
                match_ms=c["match_ms"], icp_ms=c["icp_ms"])
            add(obj, f"opencv ppf + icp dense ({other})", so)
            add(obj, "opencv ppf voting (most votes)", sv)
            add(obj, f"opencv ppf + icp voxel ({args.pick})", sx, icp_ms=c["icp_voxel_ms"])
            add(obj, f"opencv ppf + icp voxel ({other})", sxo)
        if have_same:
            jr = load_register(os.path.join(args.out, f"obj{obj}.same.json"))
            if jr is None or "cam_R_m2c" not in jr:
                row += ["failed"]
            else:
                s = score(peers.pose_matrix(jr["cam_R_m2c"], jr["cam_t_m2c"]))
                tot["same"] += s["correct"]
                ms = float((jr.get("timings_ms") or {}).get("method", jr.get("time_ms", 0.0)))
                tms["same"].append(ms)
                row += [f"{short(s)}, {f0(ms)} ms"]
                add(obj, "realreg ppf (OpenCV's voxel clouds)", s, time_ms=ms)
        lines.append("| " + " | ".join(row) + " |")

    n = len(objs)
    mean = lambda v: statistics.fmean(v) if v else None  # noqa: E731
    m = {k: mean(v) for k, v in tms.items()}
    cv_ms = m["train"] + m["match"] + m["icp"] if m["train"] is not None else None
    ms = f0(m["rr"]) + (f" ({f0(m['tab'])} + {f0(m['mat'])})" if m["tab"] is not None else "")
    total = ["**total**", f"**{tot['rr']}/{n}**", "", "", f"mean {ms}",
             f"**{tot['cv']}/{n}** ({'lowest residual' if other == 'residual' else 'most votes'}: "
             f"{tot['cv_other']}/{n})", "", "", f"mean {f0(m['train'])}",
             f"mean {f0(m['match'])}", f"mean {f0(m['icp'])}", f"{tot['voted']}/{n}",
             f"{tot['vox']}/{n} ({'lowest residual' if other == 'residual' else 'most votes'}: "
             f"{tot['vox_other']}/{n}), ICP mean {f0(m['icp_vox'])} ms"]
    if have_same:
        total += [f"{tot['same']}/{n}, mean {f0(m['same'])} ms"]
    lines.append("| " + " | ".join(total) + " |")

    first = next(iter(cv.values()), {})
    print(f"\n### PPF: realreg `--method ppf` vs. OpenCV {first.get('opencv', '?')} "
          f"`cv2.ppf_match_3d`, BOP {os.path.basename(os.path.normpath(args.root))} scene "
          f"{args.scene} image {args.im}, ADD(-S)-0.1d (mm, one thread)\n")
    print("\n".join(lines))
    print()
    if m["rr"] and cv_ms:
        print(f"Time ratio realreg / OpenCV: **{m['rr'] / cv_ms:.3f}×** (means per object: "
              f"realreg's `eval bop` time {f0(m['rr'])} ms, which includes its voxels and normals; "
              f"OpenCV's train + match + ICP {f0(cv_ms)} ms on clouds prepared beforehand)"
              + (f"; realreg table / OpenCV train {m['tab'] / m['train']:.4f}×, realreg match "
                 f"(voting, refinement, re-scoring) / OpenCV match + ICP "
                 f"{m['mat'] / (m['match'] + m['icp']):.3f}×" if m["tab"] is not None else "") + ".")
    if first:
        print(f"OpenCV: voting (train, match) on the voxel clouds realreg's PPF gets; ICP "
              f"(100 iterations, tolerance 0.005, rejection 2.5, 8 levels) of the top "
              f"{len(first['voted'])} results on the dense clouds (the 50,000-point model sample "
              f"and every masked depth point) and, in its own column, on the voxel clouds; the "
              f"pose reported is the ICP'd result with "
              + ("the most votes (OpenCV's order)" if args.pick == "votes"
                 else "the lowest ICP residual (#k: its rank by votes)")
              + "; 'voting alone': the most-voted result before ICP. Scene normals: "
              + ("PCA over 30 neighbours toward the camera (realreg's)"
                 if first.get("scene_normals") == "pca"
                 else "cv2.ppf_match_3d.computeNormalsPC3d (30 neighbours, toward the camera)") + ".")
        pts = ", ".join(f"{o}: {cv[o]['model_points']}→{cv[o]['model_sampled']} / "
                        f"{cv[o]['scene_points']}→{cv[o]['scene_sampled']}" for o in sorted(cv))
        print(f"Voxel-cloud → OpenCV-sampled points, model / scene: {pts}.")
        if bench:
            print("realreg's table points (model at 0.05 × diameter, at most 2,000) / voxel-cloud scene points: " + ", ".join(
                f"{o}: {v}" for o, v in sorted(load_realreg_bench_points(args.realreg_bench).items())) + ".")
        print(f"realreg ADD(-S)-0.1d as `eval bop` printed it: {rr_all.get('correct')}/"
              f"{len(rr_all.get('instances', []))}, BOP AR {rr_all.get('ar', float('nan')):.3f}.")
    if args.json:
        with open(args.json, "w") as f:
            for s in scored:
                f.write(json.dumps(s) + "\n")
    return 0


def load_realreg_bench_points(path):
    """`realreg bench ppf` rows: obj -> "sampled model / prepared scene" points."""
    rows = {}
    for line in open(path):
        f = line.split()
        if len(f) >= 6 and f[0].isdigit():
            rows[int(f[0])] = f"{f[1]} / {f[2]}"
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=["opencv", "table"])
    ap.add_argument("--root", required=True)
    ap.add_argument("--scene", type=int, default=2)
    ap.add_argument("--im", type=int, default=3)
    ap.add_argument("--objs", help="comma-separated object ids (default: all in the frame)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--repeat", type=int, default=1, help="OpenCV match + ICP runs (median)")
    ap.add_argument("--top", type=int, default=8, help="OpenCV results refined by ICP")
    ap.add_argument("--scene-normals", choices=["pca", "opencv"], default="pca")
    ap.add_argument("--realreg", help="realreg eval bop --json output (table)")
    ap.add_argument("--realreg-bench", help="realreg bench ppf output (table)")
    ap.add_argument("--pick", choices=["votes", "residual"], default="votes")
    ap.add_argument("--json", help="write the scored rows here (table)")
    args = ap.parse_args()
    if args.what == "opencv":
        return run_opencv(args)
    if not args.realreg:
        ap.error("table needs --realreg")
    return run_table(args)


if __name__ == "__main__":
    sys.exit(main())
