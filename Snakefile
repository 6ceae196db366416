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


# The end of the pipeline: every (source, morphology) exported, the curation reports and
# the training-mix manifests.
rule all:
    default_target: True
    input:
        rules.manifests.output,
        rules.curate.input,
