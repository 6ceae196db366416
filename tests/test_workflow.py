"""The Snakemake workflow: job expansion, overlays, validation at start-up, lint, a real run,
and DVC driving it from a fresh clone."""

from __future__ import annotations

import json
import re

import pytest
import yaml

from ego2robot.versioning import code_inputs
from tests.helpers import SHARED_DATA, SMALL_SYNTHETIC, copy_repo, set_params, snakemake
from tests.test_code_inputs import check_edits_plan_their_rules, planned_jobs, rule_scripts


@pytest.fixture()
def repo(tmp_path):
    return copy_repo(tmp_path / "repo")


def _planned_outputs(result) -> list[str]:
    lines = re.findall(r"^\s*output: (data/.+)$", result.stdout, re.M)
    return sorted({name.strip() for line in lines for name in line.split(",")})


def _job_counts(result) -> dict[str, int]:
    table = result.stdout.split("Job stats:")[1].split("Reasons")[0]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.M)}


EPISODES = ["bimanual-000", "left-000", "right-000", "right-001"]


def test_dry_run_expands_one_job_per_episode_and_stage(repo):
    result = snakemake(repo, "-n", "--cores", "2")
    params = yaml.safe_load((repo / "params.yaml").read_text())
    morphologies = params["robots"]["sets"]["all15"]
    assert _planned_outputs(result) == sorted(
        [f"data/action/synthetic/{e}/gripper.parquet" for e in EPISODES]
        + [f"data/episodes/synthetic/{e}" for e in EPISODES]
        + [f"data/reach/{m}/reach_map.npz" for m in morphologies]
        + [f"data/robot/synthetic/{e}/{m}/base.json" for e in EPISODES for m in morphologies]
        + [f"data/visual/synthetic/{e}/{name}.npz" for e in EPISODES for name in ("masks", "inpaint", "depth")]
        + [
            f"data/robot/synthetic/{e}/{m}/{name}"
            for e in EPISODES
            for m in morphologies
            for name in ("composite.mp4", "joints.npz", "frames.parquet")
        ]
        + [f"data/curate/synthetic/{m}/l3/{e}.json" for e in EPISODES for m in morphologies]
        + [
            f"data/curate/synthetic/{m}/{name}"
            for m in morphologies
            for name in ("frames.parquet", "report.json", "report.md")
        ]
        + [f"data/export/synthetic/{m}" for m in morphologies]
        + [f"data/manifests/{r['name']}.{ext}" for r in params["mix"]["ratios"] for ext in ("json", "md")]
        + [
            f"data/report/synthetic/{m}/{name}.png"
            for m in morphologies
            for name in ("contact_sheet", "trajectory", "base", "curation")
        ]
        + ["data/report/robots.png"]
    )
    assert _job_counts(result) == {
        "ingest_episode": 4,
        "action_episode": 4,
        "reach_map": 15,
        "base_episode": 60,
        "masks_episode": 4,
        "inpaint_episode": 4,
        "depth_episode": 4,
        "render_episode": 60,
        "audit_episode": 60,
        "curate_dataset": 15,
        "export_dataset": 15,
        "manifests": 1,
        "report_dataset": 15,
        "report_gallery": 1,
        "all": 1,
        "total": 263,
    }


def test_overlay_configfile_adds_and_disables_sources(repo):
    overlay = repo / "my_sources.yaml"
    overlay.write_text(
        yaml.safe_dump(
            {
                "sources": {
                    "synthetic": {"enabled": False},
                    "synthetic_b": {
                        "adapter": "synthetic",
                        "path": None,
                        "enabled": True,
                        "speed_factor": 0.6,
                        "seed": 7,
                        "episodes": {"right": 0, "left": 2, "bimanual": 0},
                        "width": 160,
                        "height": 120,
                        "fps": 10,
                        "fovy_deg": 70,
                        "duration_s": 1.0,
                    },
                }
            }
        )
    )
    result = snakemake(repo, "-n", "--cores", "2", "--configfile", "my_sources.yaml")
    assert [o for o in _planned_outputs(result) if o.startswith("data/episodes")] == [
        "data/episodes/synthetic_b/left-000",
        "data/episodes/synthetic_b/left-001",
    ]


def test_misspelt_key_stops_the_run_naming_it(repo):
    set_params(repo, {"curation": {"l2": {"max_invalid_ratoi": 0.5}}})
    result = snakemake(repo, "-n", "--cores", "1", check=False)
    assert result.returncode != 0
    assert "curation.l2.max_invalid_ratoi: unknown key" in result.stdout + result.stderr


def test_out_of_range_value_stops_the_run_naming_it(repo):
    set_params(repo, {"curation": {"l2": {"max_invalid_ratio": 1.5}}})
    result = snakemake(repo, "-n", "--cores", "1", check=False)
    assert result.returncode != 0
    assert "curation.l2.max_invalid_ratio: 1.5 is greater than the maximum of 1" in result.stdout + result.stderr


def test_lint_is_clean(repo):
    result = snakemake(repo, "--lint", check=False)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow
def test_ingest_target_runs_for_real(repo):
    set_params(
        repo, {"sources": {"synthetic": {**SMALL_SYNTHETIC, "episodes": {"right": 0, "left": 1, "bimanual": 1}}}}
    )
    snakemake(repo, "--cores", "2", "--workflow-profile", "workflow/profiles/default", "ingest")
    for episode in ("left-000", "bimanual-000"):
        folder = repo / "data/episodes/synthetic" / episode
        assert {p.name for p in folder.iterdir()} >= {
            "episode.json",
            "rgb.mp4",
            "camera.parquet",
            "hands.parquet",
            "gt",
        }
        assert (repo / f"logs/ingest/synthetic/{episode}.log").is_file()
        assert (repo / f"logs/benchmarks/ingest/synthetic/{episode}.tsv").is_file()
    # Nothing left to do, and no temporary folders left behind.
    assert "Nothing to be done" in snakemake(repo, "-n", "--cores", "1", "ingest").stdout
    assert not [p for p in (repo / "data/episodes/synthetic").iterdir() if p.name.startswith(".")]


@pytest.mark.slow
def test_every_adapter_feeds_the_action_stage_inside_snakemake(repo, tmp_path):
    from ego2robot.io import tables
    from ego2robot.sources import synthetic
    from tests import dataset_builders as build

    ep = build.small_episode("bimanual-000")
    raw = tmp_path / "raw"
    build.build_egodex(raw / "egodex", ep)
    build.build_vitra(raw / "vitra", ep)
    build.build_egoverse_zarr(raw / "egoverse", ep)
    synthetic.write_episode(ep, raw / "mine" / "take-01")
    sources = {
        "synthetic": {"enabled": False},
        "egodex": {"enabled": True, "path": str(raw / "egodex")},
        "vitra": {"enabled": True, "path": str(raw / "vitra")},
        "egoverse": {"enabled": True, "path": str(raw / "egoverse")},
        "mine": {"adapter": "folder", "enabled": True, "path": str(raw / "mine"), "speed_factor": 1.0},
    }
    (repo / "mine.yaml").write_text(yaml.safe_dump({"sources": sources}))
    snakemake(
        repo, "action", "--cores", "2", "--workflow-profile", "workflow/profiles/default", "--configfile", "mine.yaml"
    )
    grippers = sorted((repo / "data/action").glob("*/*/gripper.parquet"))
    assert sorted(p.parts[-3] for p in grippers) == sorted(n for n, s in sources.items() if s["enabled"])
    for path in grippers:
        table = tables.read_table(path, tables.GRIPPER_SCHEMA)
        for side in ("left", "right"):
            arrays = tables.gripper_arrays(table, side)
            assert len(arrays["frame"]) == ep.meta.num_frames and arrays["valid"].all()


REAL_VIDEO = SHARED_DATA / "human_hand_video.mp4"


def _path_b_overlay(repo, videos, **extra) -> None:
    (repo / "pb.yaml").write_text(
        yaml.safe_dump(
            {
                "sources": {
                    "synthetic": {"enabled": False},
                    "my_videos": {
                        "enabled": True,
                        "path": str(videos),
                        "max_duration_s": 3.0,
                        "max_side_px": 320,
                        "task": "move the hand over the desk",
                        **extra,
                    },
                },
                "robots": {"use": ["viperx"]},
            }
        )
    )


@pytest.mark.slow
def test_a_video_without_hands_yields_no_episode_and_a_reason(repo, tmp_path):
    import numpy as np

    from ego2robot.io.video import write_video

    videos = tmp_path / "videos"
    videos.mkdir()
    write_video(videos / "empty_desk.mp4", (np.full((120, 160, 3), 90, np.uint8) for _ in range(20)), 10.0)
    _path_b_overlay(repo, videos)
    snakemake(repo, "--cores", "2", "--workflow-profile", "workflow/profiles/default", "--configfile", "pb.yaml")
    segments = json.loads((repo / "data/segments/my_videos/empty_desk.json").read_text())
    assert segments["segments"] == [] and "no hand" in segments["reason"]
    assert not (repo / "data/episodes/my_videos").exists() or not list((repo / "data/episodes/my_videos").iterdir())
    # Path B's code inputs: an edit plans exactly the rules whose code imports the module
    # (tests/test_code_inputs.py does the Path A rules).
    check_edits_plan_their_rules(repo, {"hands_video", "segment_video"}, "--configfile", "pb.yaml")


@pytest.mark.slow
@pytest.mark.skipif(not REAL_VIDEO.is_file(), reason=f"real test recording not found at {REAL_VIDEO}")
def test_path_b_runs_from_a_raw_video_to_the_composite(repo, tmp_path):
    videos = tmp_path / "videos"
    videos.mkdir()
    (videos / "desk_hand.mp4").symlink_to(REAL_VIDEO)
    _path_b_overlay(repo, videos)
    set_params(repo, {"inpaint": {"adjacent_episodes": True}})  # an option: its jobs' inputs are checked below
    snakemake(repo, "--cores", "2", "--workflow-profile", "workflow/profiles/default", "--configfile", "pb.yaml")
    segments = json.loads((repo / "data/segments/my_videos/desk_hand.json").read_text())["segments"]
    assert segments and all(s["instruction"] == "move the hand over the desk" for s in segments)
    for seg in segments:
        meta = json.loads((repo / f"data/episodes/my_videos/{seg['episode']}/episode.json").read_text())
        assert meta["num_frames"] == seg["end_frame"] - seg["start_frame"] and meta["hands"] == ["right"]
        assert meta["camera_motion"] == "estimated" and meta["provenance"]["path"] == "B"
        assert (repo / f"data/robot/my_videos/{seg['episode']}/viperx/composite.mp4").is_file()
    _no_exported_frame_shows_the_person(repo, [seg["episode"] for seg in segments])
    # Each episode's fill also copied from the episodes cut next to it (inpaint.adjacent_episodes).
    assert len(segments) > 1, segments
    for k, seg in enumerate(segments):
        line = re.search(
            r"(\d+) frames of the episodes before and (\d+) after",
            (repo / f"logs/inpaint/my_videos/{seg['episode']}.log").read_text(),
        )
        counts = tuple(map(int, line.groups())) if line else (0, 0)
        touching = (
            k > 0 and segments[k - 1]["end_frame"] == seg["start_frame"],
            k + 1 < len(segments) and segments[k + 1]["start_frame"] == seg["end_frame"],
        )
        assert tuple(c > 0 for c in counts) == touching, (seg, counts)

    # A masks key that A.1's mask filter does not read (the temporal close) reruns the masks
    # stage and what follows it, not Path B from the hands stage on.
    overlay = yaml.safe_load((repo / "pb.yaml").read_text())
    overlay["masks"] = {"postprocess": {"temporal_close_frames": 1}}
    (repo / "pb.yaml").write_text(yaml.safe_dump(overlay))
    planned = _job_counts(snakemake(repo, "-n", "--cores", "2", "--configfile", "pb.yaml"))
    assert planned.get("masks_episode") == len(segments), planned
    assert not {"hands_video", "segment_video", "episode_from_segment"} & set(planned), planned

    # Turning the adjacent-episode option off reruns the fills (their sources change) and
    # what reads them, not the masks.
    overlay["masks"] = {}
    overlay["inpaint"] = {"adjacent_episodes": False}
    (repo / "pb.yaml").write_text(yaml.safe_dump(overlay))
    planned = _job_counts(snakemake(repo, "-n", "--cores", "2", "--configfile", "pb.yaml"))
    assert planned.get("inpaint_episode") == len(segments) and "masks_episode" not in planned, planned

    # Every rule's code inputs: an edit plans exactly the rules whose code imports the module.
    # A dry run stops at the segment checkpoint when it reruns, so the rules after it are
    # checked with edits outside the code of the rules up to it (masks, inpaint and depth run
    # nothing the hands stage's mask filter does not: tests/test_code_inputs.py checks them
    # on Path A), and episode_from_segment (whose code is the segment rule's) by its planned
    # inputs when forced.
    (repo / "pb.yaml").write_text(yaml.safe_dump({k: v for k, v in overlay.items() if k not in ("masks", "inpaint")}))
    scripts = rule_scripts(repo)
    code = {
        rule: set(code_inputs.script_code_inputs(repo, repo / f"workflow/scripts/{s}.py"))
        for rule, s in scripts.items()
    }
    upstream = code["hands_video"] | code["segment_video"]
    after = {rule for rule in code if not code[rule] <= upstream} - {"ingest_episode"}
    assert {"render_episode", "curate_dataset", "export_dataset"} <= after, after
    check_edits_plan_their_rules(repo, after, "--configfile", "pb.yaml", never_edit=upstream)
    forced = planned_jobs(
        snakemake(repo, "-n", "--cores", "2", "--configfile", "pb.yaml", "-R", "episode_from_segment").stdout
    )
    assert forced["episode_from_segment"][1] == code["episode_from_segment"]


# Share of the frame by which the person fraction recomputed on the encoded composite may exceed
# the bar (see _no_exported_frame_shows_the_person).
RECOMPUTE_SLACK = 0.01


def _no_exported_frame_shows_the_person(repo, episodes) -> None:
    """The L1 check person_visible on the frames curation kept for export: the render stage's
    recorded ``person_fraction`` is under the bar, and recomputed on the decoded composite (the
    robot's pixels approximated as where it differs from the inpainted frame) it stays within
    ``RECOMPUTE_SLACK`` of it; plus the curation report's count of the frames it removed.

    The slack is there because the render stage measures the frame before MP4 encoding with the
    exact robot mask, and the test can only see the encoded frame and a thresholded difference:
    CI saw 0.0205 recomputed on a frame the stage had measured under 0.02."""
    import numpy as np

    from ego2robot.config import load_params
    from ego2robot.curation.person_check import PersonCheck
    from ego2robot.io import tables, video
    from ego2robot.io import visual as visual_io
    from ego2robot.io.curated import read_curated

    params = load_params(repo / "params.yaml")["curation"]
    report = json.loads((repo / "data/curate/my_videos/viperx/report.json").read_text())
    assert "person_visible" in report["frames"]["by_reason"]
    assert "| person_visible |" in (repo / "data/curate/my_videos/viperx/report.md").read_text()
    curated = read_curated(repo / "data/curate/my_videos/viperx")
    bar = params["l1"]["max_person_fraction"]
    exported = 0
    with PersonCheck(params["person_visible"]) as check:
        for episode in episodes:
            kept = np.flatnonzero(curated[episode]).tolist()
            if not kept:
                continue
            recorded = tables.read_render_frames(repo / f"data/robot/my_videos/{episode}/viperx/frames.parquet")
            assert (recorded["person_fraction"][kept] <= bar).all(), (episode, recorded["person_fraction"][kept].max())
            inpainted = visual_io.read_inpainted(repo / f"data/visual/my_videos/{episode}/inpaint.npz")
            source = video.iter_frames_at(repo / f"data/episodes/my_videos/{episode}/rgb.mp4", kept)
            composite = video.iter_frames_at(repo / f"data/robot/my_videos/{episode}/viperx/composite.mp4", kept)
            for t, frame, out in zip(kept, source, composite):
                robot = np.abs(out.astype(int) - inpainted.apply(t, frame).astype(int)).max(axis=2) > 40
                fraction = check(out, robot)
                assert fraction <= bar + RECOMPUTE_SLACK, (episode, t, fraction)
                exported += 1
    print(
        f"person_visible: {report['frames']['by_reason']['person_visible']} frames removed, {exported} exported checked"
    )
