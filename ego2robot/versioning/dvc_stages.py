"""``dvc.yaml`` written from ``workflow/dvc.template.yaml``, its code deps computed.

The template is ``dvc.yaml`` as a person reads it (stages, params, comments), except that a
stage's package code is one line, ``- code: [masks, inpaint, depth]``: the
``workflow/scripts`` its Snakemake rules run. :func:`render` replaces that line with the
files :func:`ego2robot.versioning.code_inputs.script_code_inputs` finds for those scripts —
the same list the rules' ``code=`` inputs have — so editing a module reruns exactly the DVC
stages (and the Snakemake jobs) whose code imports it. ``##`` lines are the template's own.

``python -m ego2robot.versioning.dvc_stages`` (``make dvc-yaml``) writes ``dvc.yaml``;
``--check`` exits 1, naming the first differing line, when the committed file is stale.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from ego2robot.versioning.code_inputs import script_code_inputs

TEMPLATE = Path("workflow/dvc.template.yaml")
OUTPUT = Path("dvc.yaml")
HEADER = (
    "# Written by `make dvc-yaml` from workflow/dvc.template.yaml (edit that file): the\n"
    "# package files in each stage's deps are computed from the imports of its scripts.\n"
)
_CODE_LINE = re.compile(r"^(?P<indent>\s*)- code: \[(?P<scripts>[\w ,]*)\]\s*$")


def render(root: Path) -> str:
    """The text of ``dvc.yaml`` for the repository at ``root``."""
    root = Path(root)
    lines = [HEADER.rstrip("\n")]
    for line in (root / TEMPLATE).read_text().splitlines():
        if line.startswith("##"):
            continue
        match = _CODE_LINE.match(line)
        if not match:
            lines.append(line)
            continue
        lines += [f"{match['indent']}- {f}" for f in _scripts_code(root, match["scripts"])]
    return "\n".join(lines) + "\n"


def stage_code(root: Path) -> dict[str, set[str]]:
    """Each stage of the template → the package files its ``code:`` line stands for."""
    root = Path(root)
    out: dict[str, set[str]] = {}
    stage = None
    for line in (root / TEMPLATE).read_text().splitlines():
        named = re.match(r"^  ([\w-]+):$", line)
        if named:
            stage = named.group(1)
        match = _CODE_LINE.match(line)
        if match and stage:
            out[stage] = set(_scripts_code(root, match["scripts"]))
    return out


def _scripts_code(root: Path, scripts: str) -> list[str]:
    files: set[str] = set()
    for script in (s.strip() for s in scripts.split(",") if s.strip()):
        path = root / "workflow/scripts" / f"{script}.py"
        if not path.is_file():
            raise FileNotFoundError(f"{root / TEMPLATE}: no script {path}")
        files |= set(script_code_inputs(root, path))
    return sorted(files)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, default=Path("."), help="the repository (default: .)")
    parser.add_argument("--check", action="store_true", help="exit 1 if dvc.yaml is not what would be written")
    args = parser.parse_args(argv)
    text = render(args.root)
    target = args.root / OUTPUT
    if args.check:
        current = target.read_text() if target.is_file() else ""
        if current != text:
            old, new = current.splitlines(), text.splitlines()
            line = next((i for i, (a, b) in enumerate(zip(old, new, strict=False)) if a != b), min(len(old), len(new)))
            print(f"{target}: stale at line {line + 1} (run `make dvc-yaml`)", file=sys.stderr)
            return 1
        return 0
    target.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
