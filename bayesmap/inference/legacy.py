"""Reading run files written by earlier releases: model-class aliases and channel kinds.

Run files (``posterior.nc``, emcee's ``run.h5``, campaign folders) store the model class
as ``module:qualname``.  The modules of the flat layout before release 0.x moved into the
stage subpackages; :data:`MODEL_CLASS_ALIASES` maps the old paths to the new ones, so a run
written then still loads, resumes (the stored configuration compares equal) and
re-renders.  Files of those releases store no channel kinds either: :func:`channel_kind`
gives the kind their containers had, from the channel's name and frame — the only place
where a kind is inferred rather than declared.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["MODEL_CLASS_ALIASES", "canonical_model_class", "channel_kind", "upgrade_config"]

MODEL_CLASS_ALIASES: dict[str, str] = {
    "bayesmap.linear:SurfaceModel": "bayesmap.model.surface:SurfaceModel",
    "bayesmap.photocentre:RelinearizedModel": "bayesmap.model.photocentre:RelinearizedModel",
}
"""Model-class paths of the flat layout (release 73eef60 and before) and where the classes live
now."""


def canonical_model_class(path: str) -> str:
    """The current ``module:qualname`` of a stored model class (unchanged if it has not moved)."""
    return MODEL_CLASS_ALIASES.get(path, path)


def upgrade_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """A stored run configuration in today's terms (its model class canonical), for comparison on
    resume."""
    out = dict(config)
    if "model_class" in out:
        out["model_class"] = canonical_model_class(str(out["model_class"]))
    return out


def channel_kind(name: str, frame: str) -> str:
    """The kind of a channel stored without one: what the containers of those releases made."""
    if frame == "sky":
        return "along_scan" if name == "w" else "moments"
    return {"x": "astrometry", "y": "astrometry", "flux": "photometry"}.get(name, "moments")
