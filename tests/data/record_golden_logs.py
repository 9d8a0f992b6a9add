"""Record tests/data/golden_logs.json: every built-in scenario's log digest and error measures,
with the environment (pinned package versions, machine) they hold for.

    python tests/data/record_golden_logs.py        # under the versions of constraints.txt

Run it only when a change is meant to change the logs, and say why in the commit.
"""
from __future__ import annotations

import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import pidac
from pidac.sim.provenance import environment, log_digest

OUT = Path(__file__).with_name("golden_logs.json")


def depends_on(name: str) -> list[str]:
    """The pinned packages whose version can change this scenario's bits."""
    sc = pidac.load_scenario(name)
    deps = ["numpy", "scipy", "numba", "llvmlite"]
    if sc.simulation.plant == "mujoco":
        deps.append("mujoco")
    if type(sc.arm).__name__ == "UrdfArm":
        deps += ["pin", "example-robot-data", "casadi", "c_compiler"]   # the generated model code
    return deps


def record(name: str) -> dict:
    r = pidac.simulate(name)
    m = r.metrics()
    return {"sha256": log_digest(r), "n": int(r.t.size), "diverged": bool(r.diverged),
            "depends_on": depends_on(name), "rms": m["rms"], "max": m["max"]}


def main() -> int:
    env = environment()
    names = sorted(pidac.builtin_names())
    pool = ProcessPoolExecutor(max_workers=os.cpu_count() or 1, mp_context=get_context("spawn"))
    data = {"environment": {k: env[k] for k in ("python", "machine", "packages", "c_compiler")}
            | {"avx512": "AVX512F" in env["cpu_features"]},
            "scenarios": dict(zip(names, pool.map(record, names)))}
    pool.shutdown()
    OUT.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"{len(data['scenarios'])} scenarios recorded into {OUT.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
