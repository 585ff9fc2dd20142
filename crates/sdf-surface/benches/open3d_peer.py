"""The peer figures for the relaxation: Open3D's Poisson-disk sampler (`pip install open3d`;
Yuksel's sample elimination over 5x as many uniform samples, its defaults) on the same OBJ
and point count, timed, with its points written for `relax_only --peer`:

    python3 crates/sdf-surface/benches/open3d_peer.py MODEL.obj POINTS [RUNS] [OUT.txt]
    cargo run --release -p sdf-surface --example relax_only -- MODEL.obj POINTS 3 --peer OUT.txt

The second line times the relaxation in the same session and prints both point sets'
spacing figures (sdf_surface::quality, the same metric for both).
"""
import statistics
import sys
import time

try:
    import open3d as o3d
except ImportError as e:
    print(f"open3d_peer: skipped: `pip install open3d` first ({e})")
    sys.exit(0)


def main():
    args = sys.argv[1:]
    if len(args) < 2:
        print(__doc__)
        sys.exit(2)
    path, count = args[0], int(args[1])
    runs = int(args[2]) if len(args) > 2 else 3
    out = args[3] if len(args) > 3 else "open3d_points.txt"
    mesh = o3d.io.read_triangle_mesh(path)
    times, cloud = [], None
    for _ in range(runs):
        start = time.perf_counter()
        cloud = mesh.sample_points_poisson_disk(count)
        times.append(time.perf_counter() - start)
    with open(out, "w") as f:
        f.writelines("%.9g %.9g %.9g\n" % tuple(p) for p in cloud.points)
    print(
        f"{path}: open3d {len(cloud.points)} points, best {min(times):.3f} s, "
        f"median {statistics.median(times):.3f} s of {runs}; points in {out}"
    )


if __name__ == "__main__":
    main()
