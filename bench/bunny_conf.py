"""bun.conf of the Stanford bunny range scans: each scan's pose in the registered ("world") frame.

Shared by bench/bunny_recon_poses.sh and bench/bunny_recon_surface.sh. Lines
`bmesh FILE tx ty tz qx qy qz qw` (t in metres, quaternion w last); the registered point is
p_world = R(q)^T p + t (../shared/data/scans/SOURCES.md; docs/recon.md, "Coarse alignment":
R(q)^T, not R(q), is the convention that aligns the scans).
"""
import numpy as np


def world_from_scan(conf_path):
    """{scan name without .ply: 4x4 W with p_world = W p_scan}, translations in mm."""
    world = {}
    for line in open(conf_path):
        f = line.split()
        if not f or f[0] != "bmesh":
            continue
        t = np.array([float(v) for v in f[2:5]]) * 1000.0
        q = np.array([float(v) for v in f[5:9]])
        qx, qy, qz, qw = q / np.linalg.norm(q)  # bun.conf's quaternions are unit only to ~1e-6
        R = np.array([[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
                      [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
                      [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]])
        W = np.eye(4)
        W[:3, :3] = R.T  # bun.conf applies R(q)^T
        W[:3, 3] = t
        world[f[1].replace(".ply", "")] = W
    return world
