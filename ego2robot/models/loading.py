"""Local checkpoints, devices and dtypes for the model plug-ins.

A plug-in's settings name a ``checkpoint`` folder (what ``save_pretrained`` wrote: a
``config.json`` beside the weights) and a ``device``/``dtype``. Loading never downloads:
the Hugging Face hub is switched offline before ``transformers`` is imported and every
``from_pretrained`` call passes ``local_files_only=True``, so a missing file is an error
naming the key and the folder instead of a network request.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ego2robot.errors import ConfigError

DEVICES = ("auto", "cpu", "cuda")
DTYPES = ("auto", "float32", "float16", "bfloat16")


def offline() -> None:
    """Make the hub refuse network access for this process (read when it is imported)."""
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["TRANSFORMERS_OFFLINE"] = "1"
    os.environ.setdefault("HF_HUB_DISABLE_TELEMETRY", "1")


def transformers_module(key: str) -> Any:
    """``transformers``, imported offline; a one-line :class:`ConfigError` when the
    optional extra is not installed."""
    offline()
    try:
        import transformers
    except ImportError as exc:
        raise ConfigError(key, f"needs the models extra (make models, or pip install -e '.[models]'): {exc}") from None
    return transformers


def checkpoint_folder(settings: dict[str, Any], key: str, model_types: tuple[str, ...] = ()) -> Path:
    """The ``checkpoint`` folder of a plug-in's settings, checked: it exists and holds a
    ``config.json`` whose ``model_type`` is one of ``model_types`` (when given; ``key`` is
    the settings' params path, e.g. ``masks.settings.sam3``)."""
    value = settings.get("checkpoint")
    if not value:
        raise ConfigError(f"{key}.checkpoint", "no local checkpoint folder given (nothing is downloaded)")
    folder = Path(os.path.expandvars(os.path.expanduser(str(value))))
    if not folder.is_dir():
        raise ConfigError(f"{key}.checkpoint", f"checkpoint folder not found: {folder}")
    if not (folder / "config.json").is_file():
        raise ConfigError(f"{key}.checkpoint", f"{folder} holds no config.json (not a saved transformers model)")
    if model_types:
        try:
            found = json.loads((folder / "config.json").read_text()).get("model_type")
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{key}.checkpoint", f"{folder}/config.json is not readable JSON ({exc})") from None
        if found not in model_types:
            raise ConfigError(
                f"{key}.checkpoint", f"{folder} holds a {found!r} model, expected {' or '.join(model_types)}"
            )
    return folder


def resolve_device(name: str, key: str) -> Any:
    """``auto`` → CUDA when present, else CPU; ``cuda`` without a GPU is an error."""
    import torch

    if name not in DEVICES:
        raise ConfigError(f"{key}.device", f"expected one of {', '.join(DEVICES)}, got {name!r}")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{key}.device", "cuda asked for, but torch sees no CUDA device")
    return torch.device(name)


def resolve_dtype(name: str, device: Any, key: str, gpu_default: str) -> Any:
    """``auto`` → ``gpu_default`` on CUDA (half precision, as the paper runs the models),
    float32 on the CPU (half precision there is slow or unsupported)."""
    import torch

    if name not in DTYPES:
        raise ConfigError(f"{key}.dtype", f"expected one of {', '.join(DTYPES)}, got {name!r}")
    if name == "auto":
        name = gpu_default if device.type == "cuda" else "float32"
    return getattr(torch, name)


def load_pretrained(cls: Any, folder: Path, key: str, **kwargs: Any) -> Any:
    """``cls.from_pretrained(folder, local_files_only=True, **kwargs)`` with a one-line
    error naming the key and folder when the files there are not a model of that class."""
    try:
        return cls.from_pretrained(str(folder), local_files_only=True, **kwargs)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(
            f"{key}.checkpoint", f"{folder}: cannot load {getattr(cls, '__name__', cls)} ({first})"
        ) from None
