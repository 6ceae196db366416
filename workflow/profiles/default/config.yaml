# Local runs: `snakemake --workflow-profile workflow/profiles/default --cores N`.
keep-going: true            # one bad episode fails its own jobs; the rest go on
rerun-incomplete: true      # jobs killed mid-run are redone on the next start
show-failed-logs: true      # print the one-line error of a failed job
printshellcmds: true
latency-wait: 5
# Inputs up to this size are compared by checksum before an mtime alone reruns a job: files
# DVC restores (checkout, pull) get new mtimes but the same content (docs/reruns.md).
max-checksum-file-size: 200000000
