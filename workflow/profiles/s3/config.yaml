# Local execution with every input, intermediate and output in an S3 bucket (docs/storage.md):
#   snakemake --cores N --workflow-profile workflow/profiles/s3 --default-storage-prefix s3://<bucket>/<prefix>
# The bucket must exist; credentials and a non-AWS endpoint come from the environment only
# (AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY or AWS_PROFILE, SNAKEMAKE_STORAGE_S3_ENDPOINT_URL),
# never from params.yaml or this file. The prefix has no default: a forgotten one must not
# write into somebody else's bucket.
default-storage-provider: s3
# The jobs read and write local copies under .snakemake/storage/s3/<bucket>/<prefix>/; keeping
# them means a file several jobs read is downloaded once, and the run summary and
# failures.json are made from them (nothing is written under data/).
keep-storage-local-copies: true
storage-s3-retries: 5        # boto3 attempts per request ("standard" mode, exponential backoff)
keep-going: true             # one bad episode fails its own jobs; the rest go on
rerun-incomplete: true       # a job whose upload was cut is redone (its partial objects removed) on the next start
show-failed-logs: true
printshellcmds: true
latency-wait: 5
