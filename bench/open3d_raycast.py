#!/usr/bin/python3
"""Times Open3D's RaycastingScene on the exact rays dmask_render_bench traced.

usage: open3d_raycast.py RAYS_FILE [--repeats N]
RAYS_FILE holds float32 (origin xyz, direction xyz) per ray; RAYS_FILE.mesh
holds the normalized mesh (uint64 V, uint64 T, float32 V×3, uint32 T×3).
Prints JSON: rays, hits, best seconds and rays/s for test_occlusions (the
same question the D-mask renderer asks) and for cast_rays.
"""
import argparse
import json
import time

import numpy as np
import open3d as o3d


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("rays")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rays = np.fromfile(args.rays, dtype=np.float32).reshape(-1, 6)
    with open(args.rays + ".mesh", "rb") as mesh_file:
        counts = np.frombuffer(mesh_file.read(16), dtype=np.uint64)
        vertices = np.frombuffer(mesh_file.read(int(counts[0]) * 12), dtype=np.float32).reshape(-1, 3)
        triangles = np.frombuffer(mesh_file.read(int(counts[1]) * 12), dtype=np.uint32).reshape(-1, 3)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices), o3d.core.Tensor(triangles))
    tensor = o3d.core.Tensor(rays)
    scene.test_occlusions(tensor)  # builds the BVH outside the timing
    result = {"rays": int(rays.shape[0]), "open3d_version": o3d.__version__}
    for name, call in (("test_occlusions", lambda: scene.test_occlusions(tensor)),
                       ("cast_rays", lambda: scene.cast_rays(tensor))):
        best = float("inf")
        output = None
        for _ in range(args.repeats):
            start = time.perf_counter()
            output = call()
            best = min(best, time.perf_counter() - start)
        if name == "test_occlusions":
            result["hits"] = int(output.numpy().sum())
        result[name] = {"seconds": best, "rays_per_second": rays.shape[0] / best}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
