# Ego2Robot: egocentric human-hand videos → robot training data, for 15 morphologies.
# Every knob lives in params.yaml; each stage's rules live in workflow/rules/<stage>.smk.


configfile: "params.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/ingest.smk"
include: "workflow/rules/hands.smk"
include: "workflow/rules/action.smk"
include: "workflow/rules/base.smk"
include: "workflow/rules/visual.smk"
include: "workflow/rules/render.smk"
include: "workflow/rules/curate.smk"
include: "workflow/rules/export.smk"
include: "workflow/rules/report.smk"


# The end of the pipeline: every (source, morphology) exported, the curation reports, the
# training-mix manifests and the report figures.
rule all:
    default_target: True
    input:
        rules.manifests.output,
        rules.curate.input,
        rules.report_figures.input,


# With a default storage provider the summary reads the local copies of the stored files
# (STORAGE_ROOT, kept by workflow/profiles/s3) and failures.json goes there, not into data/.
onsuccess:
    from ego2robot.progress import run_summary, write_failures

    write_failures(STORAGE_ROOT or ".")
    print(run_summary(STORAGE_ROOT or "."))


onerror:
    from ego2robot.progress import run_summary, write_failures

    write_failures(STORAGE_ROOT or ".")
    print(run_summary(STORAGE_ROOT or "."))
    print("Some jobs failed: their one-line errors are above and in logs/.")
