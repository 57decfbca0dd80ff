"""Import of the optional ``paper`` extra (transformers + peft), shared by the paper-scale backbones."""

from __future__ import annotations

from typing import Any


def import_paper_extra(model_class: str, backbone: str, error: type[Exception]) -> tuple[Any, Any]:
    """``(transformers, peft)``, or ``error`` with one line saying what to install.

    ``model_class`` must exist in the installed transformers (e.g. ``VJEPA2Model``).
    """
    try:
        import peft
        import transformers
    except ImportError as e:  # the message names the module that is missing
        raise error(f"the {backbone} backbone needs the optional extra: pip install 'dill-cli[paper]' ({e})") from None
    if not hasattr(transformers, model_class):
        raise error(f"transformers {transformers.__version__} has no {model_class}; install 'dill-cli[paper]'")
    return transformers, peft
