# The image each Kubernetes pod runs (workflow/profiles/kubernetes, docs/cluster.md): this
# repository installed by `make install` (the pinned environment of requirements.lock, the EGL
# libraries headless MuJoCo renders with, the robot meshes) and nothing else. Snakemake deploys
# the workflow's sources into each pod's /workdir and moves every file through the bucket
# (docs/storage.md), so the image holds no data. Build it from the commit you run:
#   docker build -t <registry>/ego2robot:<tag> . && docker push <registry>/ego2robot:<tag>
# Not built in this repository's CI (no container daemon there); see docs/cluster.md.
FROM python:3.11-slim-bookworm

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends make git \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/ego2robot
COPY . .
# make install runs apt-get for the EGL/Mesa libraries itself (system-deps, as root).
RUN make install \
 && rm -rf /root/.cache /var/lib/apt/lists/*

ENV PATH=/opt/ego2robot/.venv/bin:$PATH \
    MUJOCO_GL=egl \
    PYOPENGL_PLATFORM=egl
WORKDIR /workdir
