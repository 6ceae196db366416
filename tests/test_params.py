"""params.yaml is complete, validated, and a bad key stops the run naming the key."""

from __future__ import annotations

import copy
import re

import pytest
import yaml

from ego2robot import config
from ego2robot.errors import ConfigError
from tests.helpers import REPO

SECTIONS = [
    "workflow",
    "sources",
    "robots",
    "hands",
    "segment",
    "vlm",
    "action",
    "masks",
    "inpaint",
    "depth",
    "base_search",
    "ik",
    "render",
    "composite",
    "curation",
    "export",
    "mix",
]


@pytest.fixture(scope="module")
def params():
    return config.load_params()


def test_default_params_are_valid_and_grouped_by_stage(params):
    assert list(params) == SECTIONS


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (["curation", "l2", "max_invalid_ratoi"], 0.5, r"curation\.l2\.max_invalid_ratoi: unknown key"),
        (["curation", "l2", "max_invalid_ratio"], 1.5, r"curation\.l2\.max_invalid_ratio: 1\.5 is greater"),
        (["sources", "synthetic", "fps"], -1, r"sources\.synthetic\.fps"),
        (["sources", "synthetic", "adapter"], "dropbox", r"sources\.synthetic\.adapter"),
        (["robots", "use"], "all16", r"robots\.use"),
        (["workflow", "episodes_per_job"], 0, r"workflow\.episodes_per_job: 0 is less than the minimum"),
        (["masks", "settings", "builtin", "grabcut_iters"], 3, r"masks\.settings\.builtin\.grabcut_iters: unknown"),
        (["masks", "settings", "builtin", "passes"], 0, r"masks\.settings\.builtin\.passes: 0 is less than"),
        (
            ["inpaint", "settings", "builtin", "max_corners"],
            1.5,
            r"inpaint\.settings\.builtin\.max_corners: 1\.5 is not",
        ),
        (["inpaint", "settings", "builtin", "ransac_px"], 0, r"inpaint\.settings\.builtin\.ransac_px: 0 is less than"),
    ],
)
def test_bad_values_name_the_key(params, path, value, message):
    bad = copy.deepcopy(params)
    node = bad
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(ConfigError, match=message):
        config.validate(bad)


# Keys whose value equals one of the paper's numbers by coincidence (our own choices).
NOT_PAPER_CONSTANTS = {"max_corners"}  # inpaint.settings.builtin: 400 corners, not A.4's 400-frame chunks


def test_paper_constants_carry_their_section():
    """Lines holding the paper's distinctive numbers name a paper section in a comment."""
    text = (REPO / "params.yaml").read_text()
    for number in ["0.003", "0.00325", "1.08", "0.65", "0.08", "400", "0.9", "511", "2404", "3650"]:
        lines = [
            line
            for line in text.splitlines()
            if re.search(rf"(?<![\d.]){re.escape(number)}(?![\d])", line.split("#")[0])
        ]
        lines = [line for line in lines if line.split(":")[0].strip() not in NOT_PAPER_CONSTANTS]
        assert lines, number
        for line in lines:
            assert re.search(r"#.*(§\s?\d|A\.\d|App\. C|Table|[Pp]aper)", line), line


def test_overlay_merges_key_by_key(tmp_path):
    overlay = tmp_path / "mine.yaml"
    overlay.write_text(yaml.safe_dump({"sources": {"synthetic": {"enabled": False}, "egodex": {"enabled": True}}}))
    merged = config.load_params(REPO / "params.yaml", [overlay])
    assert sorted(config.enabled_sources(merged)) == ["egodex"]
    assert merged["sources"]["synthetic"]["fps"] == 15  # untouched keys survive


def test_interpolation_is_resolved(tmp_path):
    overlay = tmp_path / "mine.yaml"
    overlay.write_text("sources:\n  synthetic:\n    height: ${sources.synthetic.width}\n")
    merged = config.load_params(REPO / "params.yaml", [overlay])
    assert merged["sources"]["synthetic"]["height"] == merged["sources"]["synthetic"]["width"]
