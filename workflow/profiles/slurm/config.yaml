# A SLURM cluster through Snakemake's SLURM executor plugin:
#   snakemake --profile workflow/profiles/slurm
# Every rule's `threads:` becomes --cpus-per-task and its `resources:` (mem_mb, runtime in
# minutes) become --mem and --time; the overrides below size the rules that need more than
# their defaults. Plug-in rules that run a GPU model request one with `gpu: 1` (see
# docs/cluster.md). See docs/cluster.md for partitions, accounts and grouping.
executor: slurm
jobs: 200                         # jobs in the queue at once
keep-going: true                  # one bad episode fails its own jobs; the rest go on
rerun-incomplete: true            # jobs killed (preempted, timed out) are redone on the next start
show-failed-logs: true
latency-wait: 60                  # shared file systems can show a finished file late
max-status-checks-per-second: 1
local-cores: 1                    # the aggregate rules run on the submit host
slurm-no-account: true            # set slurm-account (or remove this) where accounts exist
slurm-status-command: squeue      # no accounting database needed (sacct needs slurmdbd)
slurm-init-seconds-before-status-checks: 5
max-checksum-file-size: 200000000  # restored files (dvc checkout/pull) compare by content (docs/reruns.md)
default-resources:
  mem_mb: 2000
  runtime: 30                     # minutes
  cpus_per_task: 1
set-resources:
  reach_map:
    mem_mb: 3000
    runtime: 20
  render_episode:
    runtime: 60
  export_dataset:
    mem_mb: 4000
    runtime: 120
  # GPU plug-ins (params.yaml names a WiLoR/SAM-3/ProPainter/Depth-Anything class model):
  # give their rules a GPU here, e.g.
  # masks_episode: {gpu: 1, mem_mb: 32000, runtime: 60}
  # inpaint_episode: {gpu: 1, mem_mb: 48000, runtime: 120}
  # depth_episode: {gpu: 1, mem_mb: 16000, runtime: 30}
  # hands_video: {gpu: 1, mem_mb: 24000, runtime: 120}
# Small per-episode jobs run together as one SLURM job per episode (preparation), per
# (episode, morphology) (base search + render + audit) and per dataset (curation + export
# + figures), so the scheduler sees a few long jobs instead of many short ones. The
# manifests and the robot gallery (a few JSON files, one copy) are local rules: they run on
# the submit host.
groups:
  ingest_episode: prepare
  action_episode: prepare
  masks_episode: prepare
  inpaint_episode: prepare
  depth_episode: prepare
  base_episode: robot
  render_episode: robot
  audit_episode: robot
  # A dataset's curation and the export and figures that follow it: one job in place of
  # three submitted one after another (each waits for a status check of the one before).
  curate_dataset: dataset
  export_dataset: dataset
  report_dataset: dataset
group-components:
  prepare: 1
  robot: 1
  dataset: 1
