"""IK cost per morphology and QP backend: µs per iteration and iterations to converge.

For each robot, the same FK-sampled targets are solved from home with each installed
backend (restarts from random in-limit seeds, 500 iterations in total at most); the table
gives the median iterations to converge, the success rate and the time per iteration, and
the time ratio of each backend against piqp (the default) measured in the same run.

    python benchmarks/ik.py [--robots panda ur5e] [--targets 30]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
import qpsolvers

from ego2robot import config
from ego2robot.robots import ik, registry


def run(name: str, backend: str, targets: list, rng_seed: int = 0) -> tuple[float, float, float]:
    robot = registry.load_robot(name)
    settings = replace(ik.IKSettings.from_params(config.load_params()["ik"]), solver=backend)
    solver = ik.TcpIK(robot, settings)
    rng = np.random.default_rng(rng_seed)
    iterations, ok = [], 0
    start = time.perf_counter()
    for target in targets:
        result, used = ik.solve_with_restarts(solver, target, robot.home_qpos(), 500, rng)
        iterations.append(used)
        ok += bool(result.position_error.max() < 1e-3 and result.orientation_error.max() < 0.01)
    elapsed = time.perf_counter() - start
    return 1e6 * elapsed / sum(iterations), float(np.median(iterations)), ok / len(targets)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="*", default=config.load_params()["robots"]["sets"]["all15"])
    parser.add_argument("--targets", type=int, default=30)
    args = parser.parse_args()
    backends = [b for b in ("piqp", "daqp", "quadprog") if b in qpsolvers.available_solvers]
    print(f"{'robot':14s} {'backend':9s} {'us/iter':>8s} {'iters':>6s} {'success':>8s} {'time vs piqp':>13s}")
    for name in args.robots:
        robot = registry.load_robot(name)
        rng = np.random.default_rng(42)
        targets = []
        for _ in range(args.targets):
            q = robot.home_qpos()
            for arm in robot.arms:
                q[arm.qpos] = rng.uniform(
                    np.where(arm.continuous, -np.pi, arm.lower), np.where(arm.continuous, np.pi, arm.upper)
                )
            targets.append(ik.forward_tcp(robot, q))
        baseline = None
        for backend in backends:
            us, iters, success = run(name, backend, targets)
            baseline = baseline or us
            print(f"{name:14s} {backend:9s} {us:8.0f} {iters:6.0f} {success:8.2f} {us / baseline:13.2f}")


if __name__ == "__main__":
    main()
