"""The ``ego2robot`` command line: run one stage step outside Snakemake, or inspect params.

Examples::

    ego2robot check-params --params params.yaml --configfile my_sources.yaml
    ego2robot episodes --source synthetic
    ego2robot ingest --source synthetic --episode right-000 --out data/episodes/synthetic/right-000
    ego2robot finish-stage curate   # a DVC stage's last step: Snakemake records + metrics
    ego2robot merge-datasets --out data/merged/ego1_robot3 --manifest data/manifests/ego1_robot3.json \
        data/export/synthetic/viperx data/export/synthetic/aloha_agilex   # docs/merge.md
    ego2robot check-storage s3://my-bucket/ego2robot   # or --dvc: the DVC remote (docs/storage.md)
"""

from __future__ import annotations

import argparse
import logging
import sys

from ego2robot import config, sources
from ego2robot.errors import Ego2RobotError


def _params(args: argparse.Namespace) -> dict:
    return config.load_params(args.params, args.configfile or ())


def _source_cfg(params: dict, name: str) -> dict:
    if name not in params["sources"]:
        raise Ego2RobotError(f"params.yaml: sources.{name}: no such source (have {sorted(params['sources'])})")
    return params["sources"][name]


def _robots(args: argparse.Namespace, params: dict) -> None:
    from ego2robot.robots import facts, gallery, mjcf, registry

    names = getattr(args, "names", None) or params["robots"]["sets"]["all15"]
    if args.command == "build-robots":
        for name in names:
            print(mjcf.write_mjcf(config.robot_facts(name), config.ROBOTS_DIR))
    elif args.command == "build-meshes":
        from ego2robot.robots import meshes

        for name in names:
            if config.robot_facts(name).get("meshes"):
                print(meshes.build(name))
    elif args.command == "robot-facts":
        for name in names:
            robot = registry.load_robot(name, prefer=args.model)
            spec = robot.facts
            lo, hi = (s / 1000.0 for s in spec["gripper"]["stroke_mm"])
            reach = facts.measured_reach(robot)
            home_ok = all((a.lower <= a.home).all() and (a.home <= a.upper).all() for a in robot.arms)
            print(
                f"{name:14s} dof={len(robot.arms[0].joints)} reach={reach:.3f} (table {spec['reach_m']:.3f}, "
                f"{100 * (reach / spec['reach_m'] - 1):+.1f}%) stroke={1000 * facts.pad_gap(robot, lo):.1f}-"
                f"{1000 * facts.pad_gap(robot, hi):.1f} mm home_in_limits={home_ok} "
                f"home_contacts={facts.self_contacts(robot, robot.home_qpos())}"
            )
    else:
        print(gallery.gallery(names, args.out, model=params["render"]["robot_model"]))


def _finish_stage(stage: str) -> None:
    from ego2robot.versioning import metrics, records

    stages = records.stage_out_dirs()
    if stage not in stages:
        raise Ego2RobotError(f"dvc.yaml: no stage '{stage}' (have {sorted(stages)})")
    for folder in stages[stage]:
        print(f"{folder}: {records.export_records(folder)} Snakemake records exported")
    for path in metrics.write_stage_metrics(stage):
        print(f"wrote {path}")


def _check_storage(args: argparse.Namespace) -> None:
    """One listing of an S3 prefix (or of the DVC remote's), with the environment's
    credentials: ``ok`` or a :class:`~ego2robot.errors.StorageError` naming the bucket."""
    import os

    import boto3

    from ego2robot.storage import check_s3_bucket

    query, endpoint = args.query, args.endpoint_url or os.environ.get("SNAKEMAKE_STORAGE_S3_ENDPOINT_URL")
    if args.dvc is not None:
        from dvc.repo import Repo

        with Repo(".") as repo:
            name = args.dvc or repo.config["core"].get("remote")
            remote = repo.config["remote"].get(name or "")
            if not remote:
                raise Ego2RobotError(f".dvc/config: no DVC remote {name!r} (dvc remote add -d <name> s3://...)")
            query, endpoint = remote["url"], args.endpoint_url or remote.get("endpointurl")
    if not query or not query.startswith("s3://"):
        raise Ego2RobotError(f"check-storage: {query!r} is not an s3:// prefix")
    client = boto3.client("s3", endpoint_url=endpoint)
    check_s3_bucket(client, query, endpoint)
    print(f"ok: {query} (at {endpoint or 'AWS S3'})")


def _merge(args: argparse.Namespace) -> None:
    from ego2robot.export.lerobot.merge import merge_datasets

    info = merge_datasets(args.out, args.datasets, manifest=args.manifest, max_repeat=args.max_repeat)
    print(f"{args.out}: {info['total_episodes']} episodes, {info['total_frames']} frames, {info['total_tasks']} tasks")
    for row in info["ego2robot"]["inputs"]:
        asked = "" if row["asked_share"] is None else f", asked share {row['asked_share']:.4f}"
        print(
            f"  {row['name']}: {row['episodes']} episodes x {row['repetition']}, {row['merged_frames']} frames, "
            f"share {row['achieved_share']:.4f}{asked}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ego2robot", description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(config.REPO_ROOT / "params.yaml"), help="params file")
    parser.add_argument("--configfile", action="append", help="overlay file(s), later wins")
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("check-params", help="validate params.yaml (+ overlays) against the schema")
    episodes = commands.add_parser("episodes", help="list the episode ids of a source")
    episodes.add_argument("--source", required=True)
    ingest = commands.add_parser("ingest", help="write one episode folder")
    ingest.add_argument("--source", required=True)
    ingest.add_argument("--episode", required=True)
    ingest.add_argument("--out", required=True)
    build = commands.add_parser("build-robots", help="generate robots/mjcf/<name>.xml from robots/<name>.yaml")
    build.add_argument("names", nargs="*", help="morphologies (default: all15)")
    meshes = commands.add_parser(
        "build-meshes",
        help="read the real robots' meshes from the installed robosuite / gym-aloha files into the environment (share/ego2robot/meshes/) "
        "and write robots/mjcf/<name>_mesh.xml (make install runs it)",
    )
    meshes.add_argument("names", nargs="*", help="morphologies (default: all15; those without meshes: are skipped)")
    check = commands.add_parser("robot-facts", help="measure reach, stroke and home collisions of models")
    check.add_argument("names", nargs="*", help="morphologies (default: all15)")
    check.add_argument("--model", choices=["builtin", "mesh"], default="mesh", help="which model (default mesh)")
    gallery = commands.add_parser("gallery", help="render every morphology at home into one PNG")
    gallery.add_argument("--out", default="docs/robots.png")
    finish = commands.add_parser(
        "finish-stage",
        help="after a DVC stage's Snakemake run: export its Snakemake "
        "records into its folders and write metrics/<stage>.json (docs/versioning.md)",
    )
    finish.add_argument("stage", help="a stage of dvc.yaml")
    merge = commands.add_parser(
        "merge-datasets",
        help="merge LeRobot exports into one dataset, optionally repeating them to a mixing manifest's "
        "weights (docs/merge.md)",
    )
    merge.add_argument("--out", required=True, help="the merged dataset's folder (replaced whole)")
    merge.add_argument("--manifest", help="a mixing manifest (data/manifests/<ratio>.json): repeat to its weights")
    merge.add_argument("--max-repeat", type=int, default=10, help="most repetitions of one dataset (default 10)")
    merge.add_argument("datasets", nargs="+", metavar="DATASET_DIR", help="LeRobot v3.0 dataset folders")
    storage = commands.add_parser(
        "check-storage",
        help="check that an S3 prefix (or the DVC remote) is reachable with the environment's credentials",
    )
    storage.add_argument("query", nargs="?", help="s3://bucket/prefix")
    storage.add_argument("--dvc", nargs="?", const="", help="check the DVC remote (default: the default remote)")
    storage.add_argument("--endpoint-url", help="a non-AWS endpoint (default: $SNAKEMAKE_STORAGE_S3_ENDPOINT_URL)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    try:
        if args.command == "merge-datasets":  # reads no params.yaml
            _merge(args)
            return 0
        if args.command == "check-storage":  # reads no params.yaml
            _check_storage(args)
            return 0
        params = _params(args)
        if args.command == "check-params":
            print(
                f"ok: {len(config.enabled_sources(params))} enabled source(s), "
                f"{len(config.morphologies(params))} morphologies"
            )
        elif args.command == "episodes":
            print("\n".join(sources.list_episodes(args.source, _source_cfg(params, args.source))))
        elif args.command in ("build-robots", "build-meshes", "robot-facts", "gallery"):
            _robots(args, params)
        elif args.command == "finish-stage":
            _finish_stage(args.stage)
        elif args.command == "ingest":
            cfg = _source_cfg(params, args.source)
            sources.adapter(cfg["adapter"], args.source).ingest(cfg, args.source, args.episode, args.out)
    except Ego2RobotError as exc:
        print(f"ERROR {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
