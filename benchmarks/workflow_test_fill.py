"""CPU time of the test workflows' fill (``ego2robot.evaluation.workspace.TEST_INPAINT``) against the shipped
settings, side by side on the shared finished run's bimanual episode.

Every workflow a test runs fills its episodes with ``TEST_INPAINT`` (docs/testing.md). Here
the built-in fill (:func:`ego2robot.visual.removal.fill.inpaint_video`) runs on the rendered frames
and ground-truth arm masks of ``bimanual-000`` as ``workspace.SHARED_RUN`` configures it
(160 × 120 px, 2 s at 15 fps), alternately with three settings, ``--repeats`` times each, in
one process with one native thread:

- ``shipped``: ``params.yaml``'s ``inpaint.settings.builtin``;
- ``budget``: with the tests' source budget (``max_sources``, ``near_sources``) only;
- ``test``: with all of ``TEST_INPAINT`` (the budget, no flow refinement).

One line per run (``time.process_time``), then

    workflow_test_fill shipped_cpu_s=<a> budget_cpu_s=<b> test_cpu_s=<c> test_over_budget=<c / b>

(medians over the repeats).

    python benchmarks/workflow_test_fill.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one native thread, as in an xdist worker on 2 cores

import numpy as np  # noqa: E402

from ego2robot import config  # noqa: E402
from ego2robot.evaluation.workspace import SHARED_RUN, TEST_INPAINT  # noqa: E402
from ego2robot.sources import synthetic  # noqa: E402
from ego2robot.visual.removal.fill import inpaint_video  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    params = config.load_params()
    episode = synthetic.generate(
        {**params["sources"]["synthetic"], **SHARED_RUN["sources"]["synthetic"]}, "synthetic", "bimanual-000"
    )
    frames, masks = episode.rendered.rgb, episode.rendered.arm_mask
    shipped = params["inpaint"]["settings"]["builtin"]
    test = {**shipped, **TEST_INPAINT["inpaint"]["settings"]["builtin"]}
    budget = {**shipped, **{k: v for k, v in test.items() if k in ("max_sources", "near_sources")}}
    settings = {"shipped": shipped, "budget": budget, "test": test}
    cpu: dict[str, list[float]] = {name: [] for name in settings}
    for repeat in range(args.repeats):
        for name, value in settings.items():
            start = time.process_time()
            inpaint_video(frames, masks, value)
            cpu[name].append(time.process_time() - start)
            print(f"run setting={name} repeat={repeat} cpu_s={cpu[name][-1]:.2f}", flush=True)
    median = {name: float(np.median(v)) for name, v in cpu.items()}
    print(
        f"workflow_test_fill shipped_cpu_s={median['shipped']:.2f} budget_cpu_s={median['budget']:.2f} "
        f"test_cpu_s={median['test']:.2f} test_over_budget={median['test'] / median['budget']:.2f}"
    )


if __name__ == "__main__":
    main()
