#!/usr/bin/env python3
"""Fans an `sdf-bake batch` manifest out over a Ray cluster: one `ray.remote` task per job,
each running `sdf-bake batch MANIFEST --job N` on whichever node Ray picks. The batch's own
records make reruns skip finished jobs, so a task that fails can simply be retried.

    ray start --head                      # or connect to an existing cluster
    python3 tools/ray-batch.py jobs.toml  # SDF_BAKE=path/to/sdf-bake if not on PATH

Every node needs the `sdf-bake` binary and the manifest's folder (a shared file system).
Prints one JSON line per job (what `sdf-bake batch --job N` reported) and exits 1 if any
job failed.
"""
import json
import os
import subprocess
import sys
import tomllib

import ray


@ray.remote(num_cpus=1)
def bake(sdf_bake: str, manifest: str, job: int) -> dict:
    folder = os.path.dirname(os.path.abspath(manifest))
    report = os.path.join(folder, f".ray-job-{job}.report.jsonl")
    run = subprocess.run(
        [sdf_bake, "batch", manifest, "--job", str(job), "--report", report],
        capture_output=True,
        text=True,
    )
    lines = [json.loads(l) for l in run.stdout.splitlines() if l.strip()]
    if os.path.exists(report):
        os.remove(report)
    if not lines:
        return {"job": job, "status": "failed", "error": run.stderr.strip()[-500:]}
    return lines[0]


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    manifest = sys.argv[1]
    with open(manifest, "rb") as f:
        jobs = len(tomllib.load(f).get("job", []))
    sdf_bake = os.environ.get("SDF_BAKE", "sdf-bake")
    ray.init(address=os.environ.get("RAY_ADDRESS"))
    results = ray.get([bake.remote(sdf_bake, manifest, n) for n in range(1, jobs + 1)])
    for r in results:
        print(json.dumps(r))
    return 1 if any(r["status"] == "failed" for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
