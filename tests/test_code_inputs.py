"""A step's code inputs are computed from its imports (ego2robot/versioning/code_inputs.py):
the closure on a small package with every kind of import, dvc.yaml regenerated from its
template, and on a finished run, editing a module plans exactly the rules whose code imports
it — in Snakemake's dry run and in ``dvc status``."""

from __future__ import annotations

import contextlib
import os
import re
import textwrap
from pathlib import Path

import pytest

from ego2robot.versioning import code_inputs, dvc_stages
from tests.helpers import REPO, dvc, snakemake


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))


@pytest.fixture
def toy(tmp_path) -> Path:
    """A package with top-level, lazy, relative, string-named and plug-in imports."""
    _write(
        tmp_path,
        {
            "pyproject.toml": '[project]\nname = "x"\n[project.entry-points."ego2robot.widgets"]\n'
            'fancy = "ego2robot.plugins_impl.fancy:make"\n',
            "ego2robot/__init__.py": "",
            "ego2robot/errors.py": "",
            "ego2robot/workflow.py": """
            from ego2robot.errors import *

            def _helper():
                from ego2robot.stage_b import helper_only

            def job_a(smk):
                from ego2robot import stage_a
                _helper()

            def job_c(smk):
                from ego2robot.stage_c import run
            """,
            "ego2robot/stage_a/__init__.py": "def lazy():\n    from ego2robot import lazy_only\n",
            "ego2robot/lazy_only.py": "",
            "ego2robot/stage_a/core.py": "from . import util\n",
            "ego2robot/stage_a/util.py": "",
            "ego2robot/stage_a.py": "",  # shadowed by the package, as Python does
            "ego2robot/stage_b.py": """
            def helper_only():
                import ego2robot.deep.module
                ADAPTERS = {"x": "ego2robot.named"}

            def make():
                return make_plugin("ego2robot.widgets", "fancy")
            """,
            "ego2robot/deep/__init__.py": "",
            "ego2robot/deep/module.py": "",
            "ego2robot/named.py": "",
            "ego2robot/plugins_impl/__init__.py": "",
            "ego2robot/plugins_impl/fancy.py": "",
            "ego2robot/stage_c.py": "def run(): pass\n",
            "scripts/a.py": "from ego2robot.workflow import job_a, run_job\nrun_job(snakemake, job_a)\n",
            "scripts/pkg.py": "from ego2robot.stage_a import core\n",
        },
    )
    return tmp_path


def test_a_job_function_counts_its_lazy_imports_and_its_helpers_not_the_other_jobs(toy):
    files = code_inputs.closure(toy, "ego2robot.workflow", ("job_a",))
    names = {str(f) for f in files}
    assert names == {
        "ego2robot/__init__.py",
        "ego2robot/errors.py",
        "ego2robot/workflow.py",
        "ego2robot/stage_a/__init__.py",  # the package, not the shadowed stage_a.py
        "ego2robot/lazy_only.py",  # stage_a is imported for its names: its functions count
        "ego2robot/stage_b.py",  # through _helper, which job_a calls
        "ego2robot/deep/__init__.py",
        "ego2robot/deep/module.py",  # `import a.b` runs a's __init__
        "ego2robot/named.py",  # a module named in a string
        "ego2robot/plugins_impl/__init__.py",
        "ego2robot/plugins_impl/fancy.py",  # a plug-in group
    }, names
    assert "ego2robot/stage_c.py" not in names  # the other job's lazy import


def test_a_script_importing_a_submodule_counts_its_relative_imports(toy):
    # stage_a/__init__.py runs only its module level here: its lazy import does not count.
    assert code_inputs.script_code_inputs(toy, toy / "scripts/pkg.py") == [
        "ego2robot/__init__.py",
        "ego2robot/stage_a/__init__.py",
        "ego2robot/stage_a/core.py",
        "ego2robot/stage_a/util.py",
    ]
    with pytest.raises(ValueError, match="no top-level function"):
        code_inputs.closure(toy, "ego2robot.workflow", ("job_z",))


def test_the_hands_rule_counts_the_modules_the_issue_found_missing():
    # Issue 39: the hand-written list of hands_video omitted these, all imported by
    # hands/stage.py then (the segment step's half of it is hands/segmentation.py now).
    files = set(code_inputs.script_code_inputs(REPO, REPO / "workflow/scripts/hands.py"))
    for name in ("config.py", "sources/video.py", "sources/common.py"):
        assert f"ego2robot/{name}" in files, name
    segment = set(code_inputs.script_code_inputs(REPO, REPO / "workflow/scripts/segment.py"))
    for name in ("action/retarget.py", "action/trajectory.py", "hands/segmentation.py", "vlm/subtasks.py"):
        assert f"ego2robot/{name}" in segment, name
    # The segment step runs neither the landmarker nor the mask filter's segmenter.
    assert (
        not {"ego2robot/hands/stage.py", "ego2robot/hands/mediapipe_estimator.py", "ego2robot/visual/masks/stage.py"}
        & segment
    )
    # The action step runs no visual, hands or rendering code.
    action = code_inputs.script_code_inputs(REPO, REPO / "workflow/scripts/action.py")
    assert not [f for f in action if f.split("/")[1] in {"visual", "hands", "render", "robots", "sim"}], action


def test_the_committed_dvc_yaml_is_what_the_generator_writes():
    assert (REPO / "dvc.yaml").read_text() == dvc_stages.render(REPO), "dvc.yaml is stale: run `make dvc-yaml`"


# -- on a finished run: an edit plans exactly the rules whose code imports the module ----------

_RULE = re.compile(r"^(?:local)?(?:rule|checkpoint) (\w+):\s*$", re.M)
_SCRIPT = re.compile(r'script:\n\s+"\.\./scripts/(\w+)\.py"')


def rule_scripts(repo: Path) -> dict[str, str]:
    """Each rule with a ``script:`` → the script's name (workflow/rules/*.smk)."""
    out = {}
    for smk in sorted((repo / "workflow/rules").glob("*.smk")):
        text = smk.read_text()
        starts = [m.start() for m in _RULE.finditer(text)] + [len(text)]
        for start, end in zip(starts, starts[1:], strict=False):
            block = text[start:end]
            script = _SCRIPT.search(block)
            if script:
                out[_RULE.match(block).group(1)] = script.group(1)
    return out


def planned_jobs(dry_run: str) -> dict[str, tuple[str, set[str]]]:
    """A dry run's planned jobs: rule → (its reason, its package files among its inputs)
    (the last job of each rule; its code inputs are every job's)."""
    planned = {}
    for block in re.split(r"\n(?=(?:local)?(?:rule|checkpoint) \w+:)", "\n" + dry_run):
        rule = _RULE.match(block.strip().split("\n")[0])
        inputs = re.search(r"^\s+input: (.*)$", block, re.M)
        reason = re.search(r"^\s+reason: (.*)$", block, re.M)
        if rule and reason:
            files = {f for f in (inputs.group(1).split(", ") if inputs else []) if f.startswith("ego2robot/")}
            planned[rule.group(1)] = (reason.group(1), files)
    return planned


def edits_covering(closures: dict[str, set[str]], candidates: list[str]) -> list[str]:
    """A few modules such that every rule has one of them in its closure and one outside
    (greedy: each next module settles the most unsettled (rule, inside/outside) pairs)."""
    todo = {(rule, inside) for rule in closures for inside in (True, False)}
    chosen: list[str] = []
    while todo:
        best = max(candidates, key=lambda m: sum((m in closures[r]) == inside for r, inside in todo))
        settled = {(r, inside) for r, inside in todo if (best in closures[r]) == inside}
        if not settled:
            raise AssertionError(f"no module settles {sorted(todo)}")
        chosen.append(best)
        todo -= settled
    return chosen


def modified_deps(status: str) -> dict[str, set[str]]:
    """``dvc status``'s text → each stage's modified deps."""
    out: dict[str, set[str]] = {}
    stage = None
    for line in status.splitlines():
        if re.match(r"^[\w-]+:$", line):
            stage = line[:-1]
        elif stage and (m := re.match(r"^\t\tmodified:\s+(\S+)$", line)):
            out.setdefault(stage, set()).add(m.group(1))
    return out


@contextlib.contextmanager
def edited(repo: Path, module: str):
    """``module`` changed (a comment appended) inside the block, then restored with its
    modification time (a newer time alone makes Snakemake rerun)."""
    path = repo / module
    original, times = path.read_text(), path.stat()
    path.write_text(original + "\n# an edit that changes the file\n")
    try:
        yield
    finally:
        path.write_text(original)
        os.utime(path, ns=(times.st_atime_ns, times.st_mtime_ns))


def check_edits_plan_their_rules(
    repo: Path, rules: set[str], *dry_run_args: str, never_edit: set[str] = frozenset()
) -> list[str]:
    """On a finished run in ``repo``: for a covering set of module edits (none of
    ``never_edit``), the rules a dry run plans for each are exactly the rules (of ``rules``)
    whose code inputs hold it."""
    scripts = rule_scripts(repo)
    closures = {
        rule: set(code_inputs.script_code_inputs(repo, repo / f"workflow/scripts/{scripts[rule]}.py")) for rule in rules
    }
    candidates = sorted(str(p.relative_to(repo)) for p in (repo / "ego2robot").rglob("*.py"))
    candidates = [m for m in candidates if m not in never_edit]
    edits = edits_covering(closures, candidates)
    for module in edits:
        with edited(repo, module):
            planned = planned_jobs(snakemake(repo, "-n", "--cores", "2", *dry_run_args).stdout)
        for rule in rules:
            # A job's reason names one cause: a job upstream that reruns hides "Updated input
            # files", so a rule in the closure is checked by the edited file among its inputs.
            if module in closures[rule]:
                assert rule in planned and module in planned[rule][1], (module, rule, sorted(planned))
            elif rule in planned:  # only for a job upstream that the edit reruns
                assert not planned[rule][0].startswith("Updated input files"), (module, rule, planned[rule][0])
            if rule in planned:  # Snakemake's code inputs are the computed ones
                assert planned[rule][1] == closures[rule], (rule, planned[rule][1] ^ closures[rule])
    return edits


@pytest.mark.slow
def test_an_edited_module_reruns_exactly_the_rules_and_stages_that_import_it(reproduced_repo, tmp_path):
    repo = reproduced_repo.copy_to(tmp_path / "repo")
    # The rules with jobs in this Path A configuration (Path B's: tests/test_workflow.py).
    path_a = set(rule_scripts(repo)) - {"hands_video", "segment_video", "episode_from_segment"}
    edits = check_edits_plan_their_rules(repo, path_a)
    assert len(edits) >= 2, edits

    # dvc status: the stages whose deps hold the module, from the generated dvc.yaml.
    stages = dvc_stages.stage_code(repo)
    for module in edits:
        with edited(repo, module):
            status = dvc(repo, "status").stdout
        changed = {stage for stage, files in modified_deps(status).items() if module in files}
        assert changed == {s for s, files in stages.items() if module in files}, (module, status)
    assert "changed deps" not in dvc(repo, "status").stdout
