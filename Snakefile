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


# The last stage that exists so far; later stages replace this target as they land.
rule all:
    default_target: True
    input:
        episode_morphology_targets(
            "data/robot/{source}/{episode}/{morphology}/composite.mp4"
        ),
