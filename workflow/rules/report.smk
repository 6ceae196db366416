# Snakemake's own report (`snakemake --report report.html`): per (source, morphology) a
# contact sheet, the gripper trajectories, the robot bases and the curation counts; and the
# robot gallery.


report: "../report/workflow.rst"


rule report_dataset:
    input:
        unpack(REPORT_INPUTS),
        code=code_files("report"),
        report="data/curate/{source}/{morphology}/report.json",
    output:
        sheet=report(
            "data/report/{source}/{morphology}/contact_sheet.png",
            caption="../report/contact_sheet.rst",
            category="Visual alignment",
            subcategory="{source} / {morphology}",
            labels={
                "source": "{source}",
                "morphology": "{morphology}",
                "figure": "contact sheet",
            },
        ),
        trajectory=report(
            "data/report/{source}/{morphology}/trajectory.png",
            caption="../report/trajectory.rst",
            category="Gripper trajectories",
            subcategory="{source} / {morphology}",
            labels={
                "source": "{source}",
                "morphology": "{morphology}",
                "figure": "trajectory",
            },
        ),
        base=report(
            "data/report/{source}/{morphology}/base.png",
            caption="../report/base.rst",
            category="Base search",
            subcategory="{source} / {morphology}",
            labels={
                "source": "{source}",
                "morphology": "{morphology}",
                "figure": "bases",
            },
        ),
        curation=report(
            "data/report/{source}/{morphology}/curation.png",
            caption="../report/curation.rst",
            category="Curation",
            subcategory="{source} / {morphology}",
            labels={
                "source": "{source}",
                "morphology": "{morphology}",
                "figure": "curation",
            },
        ),
    log:
        "logs/report/{source}/{morphology}.log",
    benchmark:
        "logs/benchmarks/report/{source}/{morphology}.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        **REPORT_PARAMS,
    script:
        "../scripts/report.py"


# One file copy: on a cluster, run on the submit host.
localrules:
    report_gallery,


rule report_gallery:
    input:
        repo_files("docs/robots.png"),
    output:
        report(
            "data/report/robots.png",
            caption="../report/gallery.rst",
            category="Robot gallery",
            labels={"figure": "gallery"},
        ),
    log:
        "logs/report/gallery.log",
    benchmark:
        "logs/benchmarks/report/gallery.tsv"
    conda:
        "../envs/ego2robot.yaml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    shell:
        "cp {input:q} {output:q} 2> {log:q}"


rule report_figures:
    input:
        expand(
            "data/report/{source}/{morphology}/{name}.png",
            source=SOURCES,
            morphology=MORPHOLOGIES,
            name=["contact_sheet", "trajectory", "base", "curation"],
        ),
        "data/report/robots.png",
