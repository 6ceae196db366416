"""Typed settings of the shipped ``params.yaml`` for tests that want a variant."""

from __future__ import annotations

from ego2robot import config


def shipped_settings(cls, **overrides):
    """The typed settings ``cls`` (a dataclass registered with ``ego2robot.settings.section``)
    of the shipped ``params.yaml``, with ``overrides`` replacing single keys of its section:
    the code has no defaults, so a test's variant starts from the file's values."""
    node = config.load_params()
    for key in cls.params_key.split("."):
        node = node[key]
    return cls.from_params({**node, **overrides})


def shipped_grasp() -> dict[str, float]:
    """:func:`ego2robot.action.retarget.grasp_frames`' keyword arguments from the shipped
    ``action`` section."""
    from ego2robot.action.trajectory import grasp_settings

    return grasp_settings(config.grasp_params(config.load_params()))
