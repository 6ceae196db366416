# Kubernetes through Snakemake's executor plugin (snakemake-executor-plugin-kubernetes 0.5.1,
# `make kubernetes-plugin`; docs/cluster.md), every file in an S3 bucket (pods share no file
# system; docs/storage.md):
#   PYTHONPATH=.venv/kubernetes-plugin snakemake --profile workflow/profiles/kubernetes \
#     --default-storage-prefix s3://<bucket>/<prefix> --container-image <registry>/ego2robot:<tag>
# Each job runs in a pod of the image the Dockerfile builds (`make install` inside it); Snakemake
# uploads the workflow's sources (git-tracked files) to the bucket and each pod unpacks them.
# Credentials: SNAKEMAKE_STORAGE_S3_ACCESS_KEY / SNAKEMAKE_STORAGE_S3_SECRET_KEY (and
# SNAKEMAKE_STORAGE_S3_ENDPOINT_URL off AWS) in the submitting shell's environment; the
# executor hands them to the pods as a Kubernetes secret. Never in params.yaml or this file.
executor: kubernetes
kubernetes-namespace: default
kubernetes-cpu-scalar: 0.95       # a node's allocatable CPUs are a little under its count
default-storage-provider: s3
storage-s3-retries: 5
container-image: ego2robot:0.1.0  # the Dockerfile's image; push it to your registry and name it here
jobs: 100                         # pods at once
keep-going: true
rerun-incomplete: true
show-failed-logs: true
max-status-checks-per-second: 1
local-cores: 1                    # the aggregate rules and the two local rules run on the submit host
default-resources:
  mem_mb: 2000
  disk_mb: 4000                   # the pod's ephemeral storage: its inputs' local copies + outputs
  runtime: 30
set-resources:
  reach_map:
    mem_mb: 3000
  export_dataset:
    mem_mb: 4000
  # GPU plug-ins: e.g. masks_episode: {gpu: 1, gpu_manufacturer: nvidia, mem_mb: 32000}
