"""The VLM client against a loopback HTTP server speaking the OpenAI chat API, and the
robust parsing of A.2 subtask answers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ego2robot import config
from ego2robot.errors import ConfigError, VLMError
from ego2robot.vlm.client import AnswerRejected, ChatClient, VLMSettings, fill_prompt
from ego2robot.vlm.subtasks import Subtask, extract_json_array, merge_clips, parse_time, presplit, subtasks_from_answer
from tests.vlm_server import Script, serve_script

PARAMS = config.load_params()
GOOD = '[{"description": "pick up the cube", "start_time": 0.5, "end_time": 4.0}, {"description": "place it on the plate", "start_time": 4.0, "end_time": 9.5}]'


@pytest.fixture()
def serve():
    servers = []

    def start(*steps, timeout_s=2.0, retries=3):
        script = Script(steps)
        server = serve_script(script)
        servers.append(server)
        settings = VLMSettings.from_params(
            {
                **PARAMS["vlm"],
                "endpoint": f"http://127.0.0.1:{server.server_port}/v1",
                "model": "test-model",
                "api_key_env": "E2R_TEST_VLM_KEY",
                "timeout_s": timeout_s,
                "max_retries": retries,
                "backoff_s": 0.01,
            }
        )
        sleeps: list[float] = []
        return ChatClient(settings, sleep=sleeps.append), script, sleeps

    yield start
    for server in servers:
        server.shutdown()


def parse(text: str) -> list[Subtask]:
    return subtasks_from_answer(text, 10.0)


def test_good_answer_with_images_and_the_key_header(serve, monkeypatch):
    monkeypatch.setenv("E2R_TEST_VLM_KEY", "sekret")
    client, script, sleeps = serve(("ok", "Here you go:\n```json\n" + GOOD + "\n```"))
    tasks = client.ask("segment", [np.zeros((8, 8, 3), np.uint8)] * 2, parse)
    assert tasks == [Subtask("pick up the cube", 0.5, 4.0), Subtask("place it on the plate", 4.0, 9.5)]
    content = script.requests[0]["messages"][0]["content"]
    assert script.requests[0]["model"] == "test-model"
    assert content[0] == {"type": "text", "text": "segment"}
    assert [c["type"] for c in content[1:]] == ["image_url", "image_url"]
    assert content[1]["image_url"]["url"].startswith("data:image/jpeg;base64,")
    assert script.headers[0]["Authorization"] == "Bearer sekret" and not sleeps


def test_qwen_vl_video_request_carries_the_frames_as_one_video(serve):
    """vlm.frames_as: video gives the request vLLM's (and SGLang's) OpenAI-compatible server
    takes for Qwen VL video input: one video_url part, a data:video/jpeg;base64 URL of the
    frames' JPEGs joined by commas, each decoding to its frame; temperature and max_tokens
    from params.yaml."""
    import base64
    import dataclasses

    import cv2

    client, script, _ = serve(("ok", GOOD))
    client.settings = dataclasses.replace(client.settings, frames_as="video", temperature=0.0, max_tokens=512)
    frames = [np.full((16, 24, 3), (40 * i, 200 - 40 * i, 90), np.uint8) for i in range(4)]
    client.ask("segment", frames, parse)
    body = script.requests[0]
    assert body["temperature"] == 0.0 and body["max_tokens"] == 512
    text, video = body["messages"][0]["content"]
    assert text == {"type": "text", "text": "segment"} and video["type"] == "video_url"
    prefix = "data:video/jpeg;base64,"
    assert video["video_url"]["url"].startswith(prefix)
    jpegs = video["video_url"]["url"][len(prefix) :].split(",")
    assert len(jpegs) == 4
    for frame, jpeg in zip(frames, jpegs):
        decoded = cv2.cvtColor(
            cv2.imdecode(np.frombuffer(base64.b64decode(jpeg), np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB
        )
        assert decoded.shape == frame.shape and np.abs(decoded.astype(int) - frame).max() <= 8


def test_garbage_then_good_is_retried(serve):
    client, script, sleeps = serve(("garbage",), ("ok", "I cannot see any task."), ("ok", GOOD))
    assert len(client.ask("p", (), parse)) == 2
    assert len(script.requests) == 3 and sleeps == [0.01, 0.02]  # exponential backoff


def test_a_slow_answer_past_the_timeout_is_retried(serve):
    client, script, _ = serve(("slow", 1.5, GOOD), ("ok", GOOD), timeout_s=0.5)
    assert len(client.ask("p", (), parse)) == 2 and len(script.requests) == 2


def test_500s_then_success(serve):
    client, script, sleeps = serve(("status", 500), ("status", 503), ("ok", GOOD))
    assert len(client.ask("p", (), parse)) == 2 and len(sleeps) == 2


def test_retries_run_out_with_a_named_error(serve, caplog, monkeypatch):
    monkeypatch.setenv("E2R_TEST_VLM_KEY", "sekret")
    client, script, _ = serve(("status", 500), ("status", 500), retries=1)
    with pytest.raises(VLMError, match="HTTP 500 \\(after 2 attempts\\)"):
        client.ask("p", (), parse)
    assert "sekret" not in caplog.text


def test_client_errors_are_not_retried(serve):
    client, script, _ = serve(("status", 404))
    with pytest.raises(VLMError, match="HTTP 404"):
        client.ask("p", (), parse)
    assert len(script.requests) == 1


def test_no_endpoint_is_a_config_error():
    with pytest.raises(ConfigError, match="vlm.endpoint"):
        ChatClient(VLMSettings.from_params(PARAMS["vlm"]))


def test_prompt_template_is_filled_verbatim():
    prompt = fill_prompt(PARAMS["segment"]["prompt"], duration=60.0, task_desc="tidy the table")
    assert prompt.startswith('You are watching a first-person manipulation video (60.0s).\nTask: "tidy the table"')
    assert 'Output ONLY a JSON array: [{"description":..., "start_time":..., "end_time":...}, ...]' in prompt


def test_messy_answers_parse():
    assert extract_json_array('Sure! [{"a": 1},] Hope this helps.') == [{"a": 1}]
    assert extract_json_array('{"subtasks": [{"a": 2}]}') == [{"a": 2}]
    with pytest.raises(AnswerRejected):
        extract_json_array("no json here")
    assert parse_time("0:12.5") == 12.5 and parse_time("3s") == 3.0 and np.isnan(parse_time("soon"))
    # outside the clip → clamped; overlap → cut; too short → dropped; bad rows → skipped
    text = json.dumps(
        [
            {"description": "b", "start_time": "4", "end_time": 12},
            {"description": "a", "start_time": -2, "end_time": 5},
            {"description": "c", "start_time": 9.8, "end_time": 9.9},
            {"description": "", "start_time": 1, "end_time": 2},
            "junk",
        ]
    )
    assert subtasks_from_answer(text, 10.0) == [Subtask("a", 0.0, 5.0), Subtask("b", 5.0, 10.0)]


def test_clips_merge_into_one_timeline():
    assert presplit(150.0) == [(0.0, 60.0), (60.0, 120.0), (120.0, 150.0)]
    clips = [
        (0.0, [Subtask("open the drawer", 2.0, 40.0), Subtask("pick up the cup", 41.0, 60.0)]),
        (60.0, [Subtask("Pick up the cup", 0.0, 5.0), Subtask("put the cup away", 6.0, 30.0)]),
    ]
    assert merge_clips(clips) == [
        Subtask("open the drawer", 2.0, 40.0),
        Subtask("pick up the cup", 41.0, 65.0),
        Subtask("put the cup away", 66.0, 90.0),
    ]


def test_segment_checkpoint_makes_the_episodes_the_answers_describe(serve, tmp_path):
    """A.2 end to end on a tracked video: clips of 60 s (here 4 s), the VLM's answers parsed
    and merged, then each subtask cut out as an episode folder."""
    from ego2robot.hands import segmentation
    from ego2robot.io.episode import read_meta
    from ego2robot.sources import synthetic
    from tests.conftest import GT_CONFIG

    ep = synthetic.generate({**GT_CONFIG, "width": 160, "height": 120, "duration_s": 6.0}, "synthetic", "right-000")
    synthetic.write_episode(ep, tmp_path / "hands")
    first = '```json\n[{"description": "reach for the object", "start_time": "0.5", "end_time": 2.5},\n {"description": "pick it up", "start_time": 2.5, "end_time": 4.0},]\n```'
    second = 'Sure: [{"description": "pick it up", "start_time": 0, "end_time": 1.0}, {"description": "put it down", "start_time": 1.0, "end_time": 9.0}]'
    client, script, _ = serve(("status", 500), ("ok", first), ("ok", second))
    segment = {**PARAMS["segment"], "presplit_s": 4.0}
    vlm = {**PARAMS["vlm"], "endpoint": client.settings.endpoint, "model": "test-model", "backoff_s": 0.01}
    segments = segmentation.run_segment(
        tmp_path / "hands", tmp_path / "segments.json", segment, vlm, config.grasp_params(config.load_params())
    )
    fps = ep.meta.fps
    assert [(s["instruction"], s["start_frame"], s["end_frame"]) for s in segments] == [
        ("reach for the object", round(0.5 * fps), round(2.5 * fps)),
        ("pick it up", round(2.5 * fps), round(5.0 * fps)),  # joined across the clip boundary
        ("put it down", round(5.0 * fps), ep.meta.num_frames),  # clamped to the clip
    ]
    assert len(script.requests[1]["messages"][0]["content"]) == 1 + 8  # prompt + 2 frames per second of a 4 s clip
    assert (
        "You are watching a first-person manipulation video (4.0s)."
        in script.requests[1]["messages"][0]["content"][0]["text"]
    )
    segmentation.cut_episode(
        tmp_path / "hands", tmp_path / "segments.json", segments[1]["episode"], tmp_path / "episode"
    )
    meta = read_meta(tmp_path / "episode")
    assert meta.instruction == "pick it up" and meta.num_frames == segments[1]["end_frame"] - segments[1]["start_frame"]


def test_l3_audit_over_http_sends_the_prompt_and_4fps_frames(serve, tmp_path):
    from ego2robot.curation import l3
    from ego2robot.io.video import write_video

    video = tmp_path / "composite.mp4"
    write_video(video, (np.full((48, 64, 3), 8 * t, np.uint8) for t in range(30)), 15.0)
    client, script, _ = serve(
        ("ok", "Looks wrong."),
        ("ok", '```json\n{"is_consistent": false, "confidence": 0.9, "reasoning": "empty gripper"}\n```'),
    )
    l3_params = {**PARAMS["curation"]["l3"], "enabled": True}
    vlm = {**PARAMS["vlm"], "endpoint": "http://unused"}
    record = l3.audit_video(video, "stack the red cube", 15.0, 30, l3_params, vlm, client=client)
    assert record["status"] == l3.INCONSISTENT and record["confidence"] == 0.9 and record["frames_sent"] == 8
    content = script.requests[-1]["messages"][0]["content"]
    assert content[0]["text"] == l3.audit_prompt(l3_params["prompt"], "stack the red cube")
    assert len(content) == 1 + 8 and len(script.requests) == 2  # the prose reply was asked again
    assert l3.discards(record, l3_params)
