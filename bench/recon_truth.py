#!/usr/bin/env python3
"""Known-truth helpers of the recon benchmarks (recon_paper_scale.sh, small_bone_poses.sh).

  recon_truth.py landmarks MESH.ply              > mesh_landmarks.csv
      four landmarks: the mesh's extreme vertices along -z, +z, -x, +y (as the tibia demo sample;
      on any bone they are well spread and not collinear)
  recon_truth.py pass-landmarks TRUTH.json DIR   writes DIR/pass<k>_landmarks.csv
      the landmarks scan-sim carried into each pass frame (truth.json), 17 significant digits
  recon_truth.py pose-error TRUTH.json POSES.json MESH.ply [PASS]
      one JSON object: pass PASS's (default 2) pose in poses.json against the truth
  recon_truth.py distance-stats DISTANCE.ply
      one JSON object: count, mean, P99 (Hazen) and max of the vertex field `distance`

Binary little-endian PLY only (our files and Open3D's).
"""
import json
import sys

import numpy as np

TYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "<i2", "ushort": "<u2",
         "int16": "<i2", "uint16": "<u2", "int": "<i4", "uint": "<u4", "int32": "<i4", "uint32": "<u4",
         "float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8"}


def read_vertices(path):
    """The vertex element of a binary little-endian PLY, as numpy records."""
    with open(path, "rb") as f:
        names, n, in_vertex = [], 0, False
        assert f.readline().strip() == b"ply"
        while True:
            line = f.readline().decode().strip()
            if line.startswith("format") and "binary_little_endian" not in line:
                raise SystemExit(path + ": not binary little-endian")
            if line.startswith("element"):
                in_vertex = line.split()[1] == "vertex"
                if in_vertex:
                    n = int(line.split()[2])
            elif line.startswith("property") and in_vertex:
                parts = line.split()
                names.append((parts[2], TYPES[parts[1]]))
            elif line == "end_header":
                break
        return np.fromfile(f, dtype=np.dtype(names), count=n)


def landmarks(mesh):
    v = read_vertices(mesh)
    x, y, z = (v[c].astype(float) for c in "xyz")
    n = len(x)
    pick = [("distal", min(range(n), key=lambda i: (z[i], i))), ("proximal", max(range(n), key=lambda i: (z[i], -i))),
            ("lateral", min(range(n), key=lambda i: (x[i], i))), ("anterior", max(range(n), key=lambda i: (y[i], -i)))]
    print("name,x,y,z")
    for name, i in pick:
        print("%s,%.17g,%.17g,%.17g" % (name, x[i], y[i], z[i]))


def pass_landmarks(truth_json, out_dir):
    truth = json.load(open(truth_json))
    for k, p in enumerate(truth["passes"]):
        with open("%s/pass%d_landmarks.csv" % (out_dir, k + 1), "w") as f:
            f.write("name,x,y,z\n")
            for lm in p["landmarks"]:
                f.write("%s,%.17g,%.17g,%.17g\n" % ((lm["name"],) + tuple(lm["position_mm"])))


def pose_error(truth_json, poses_json, mesh, k=2):
    """Pass k's first_from_pass against the truth, pass1_from_mesh * mesh_from_pass_k.

    E = true^-1 * found. rotation_error_deg: the angle of E's rotation. translation_error_mm:
    |found(0) - true(0)|, the error at the origin of pass k's frame (scan-sim puts it up to
    ~500 mm from the bone, so a rotation error alone moves it by that lever). The error where it
    matters: max_vertex_displacement_mm, the largest |found(x) - true(x)| over the bone mesh's
    vertices x (in pass k's frame), and centroid_displacement_mm at their mean."""
    truth = json.load(open(truth_json))
    poses = json.load(open(poses_json))
    T = [np.array(p["mesh_from_pass"]) for p in truth["passes"]]
    true = np.linalg.inv(T[0]) @ T[k - 1]
    found = np.array(poses["passes"][k - 1]["first_from_pass"])
    E = np.linalg.inv(true) @ found
    angle = np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))
    v = read_vertices(mesh)
    X = np.stack([v["x"], v["y"], v["z"], np.ones(len(v))], 1).astype(np.float64)
    Xk = np.linalg.inv(T[k - 1]) @ X.T  # bone vertices in pass k's frame
    moved = np.linalg.norm(((found - true) @ Xk)[:3], axis=0)
    centroid = Xk.mean(axis=1)
    # The rotation error split about the bone's long axis (truth.json's first principal axis, mesh
    # frame; signed, positive: counter-clockwise about the axis) and across it: a long thin bone
    # constrains the first much less.
    w = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]) / 2  # sin(angle) * axis, pass k
    w_mesh = T[k - 1][:3, :3] @ w
    long_axis = np.array(truth["mesh_frame"]["principal_axes"][0])
    about = float(np.degrees(np.arcsin(np.clip(w_mesh @ long_axis, -1, 1))))  # signed
    across = float(np.degrees(np.arcsin(min(1.0, np.linalg.norm(w_mesh - (w_mesh @ long_axis) * long_axis)))))
    return {"rotation_error_deg": float(angle), "translation_error_mm": float(np.linalg.norm(E[:3, 3])),
            "max_vertex_displacement_mm": float(moved.max()),
            "centroid_displacement_mm": float(np.linalg.norm(((found - true) @ centroid)[:3])),
            "origin_to_bone_mm": float(np.linalg.norm(centroid[:3])),
            "rotation_about_long_axis_deg": about, "rotation_across_long_axis_deg": across,
            "rotation_error_vector_mesh_deg": [float(x) for x in np.degrees(w_mesh)]}


def distance_stats(path):
    d = read_vertices(path)["distance"].astype(np.float64)
    return {"count": int(d.size), "mean_mm": float(d.mean()),
            "p99_mm": float(np.quantile(d, 0.99, method="hazen")), "max_mm": float(d.max())}


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "landmarks":
        landmarks(args[0])
    elif cmd == "pass-landmarks":
        pass_landmarks(args[0], args[1])
    elif cmd == "pose-error":
        print(json.dumps(pose_error(args[0], args[1], args[2], int(args[3]) if len(args) > 3 else 2)))
    elif cmd == "distance-stats":
        print(json.dumps(distance_stats(args[0])))
    else:
        raise SystemExit("recon_truth.py: unknown command '%s' (landmarks, pass-landmarks, pose-error, distance-stats)" % cmd)
