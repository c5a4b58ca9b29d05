"""emcee's HDF5 backend, made safe to kill at any moment and tagged with bayesmap's configuration.

emcee's :class:`~emcee.backends.HDFBackend` writes a step in place: the chain row, then
``accepted += ...``, then the random state, and last the iteration counter.  A SIGKILL
between those writes leaves ``accepted`` counting a step that the counter does not,
and the step is then counted twice when the run resumes; a kill after the random state
but before the counter makes the resumed step use a different random state.

:class:`RunBackend` writes each step into rows of its own and commits it by writing the
iteration counter last:

* acceptance is stored per step (``accepted_steps[i]``) and summed up to the counter,
  so a half-written step is simply overwritten when the run resumes;
* the random state is double-buffered (row ``iteration % 2`` holds the state after
  ``iteration`` steps), so the committed state is never the one being written.

The run's configuration (model, data digest, parameters and priors, seed, moves) is
stored as JSON in the attribute ``bayesmap_config``; :func:`config_mismatch` compares
two configurations key by key and names the first field that differs.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from typing import Any

import emcee
import numpy as np

from bayesmap.util.types import FloatArray

CONFIG_ATTR = "bayesmap_config"

__all__ = ["CONFIG_ATTR", "RunBackend", "config_mismatch", "flatten"]


class RunBackend(emcee.backends.HDFBackend):  # type: ignore[misc]
    """HDF5 backend whose counters and random state stay consistent after a kill at any moment."""

    def open(self, mode: str = "r") -> Any:
        """Open the file, waiting up to ~10 s while another process holds its lock.

        HDF5 locks a file while it is open; a user reading ``chain.h5`` at the moment a
        step is saved would otherwise make the running fit fail.
        """
        delay, waited = 0.01, 0.0
        while True:
            try:
                return super().open(mode)
            except OSError as exc:
                busy = any(w in str(exc).lower() for w in ("lock", "already open"))
                if not busy or waited > 10.0:
                    raise
                time.sleep(delay)
                waited += delay
                delay = min(2 * delay, 0.5)

    def reset(self, nwalkers: int, ndim: int) -> None:
        super().reset(nwalkers, ndim)
        with self.open("a") as f:
            g = f[self.name]
            g.create_dataset("accepted_steps", (0, nwalkers), maxshape=(None, nwalkers), dtype=bool)
            g.create_dataset("rng_keys", (2, 624), dtype=np.uint32)
            # pos, has_gauss, cached_gaussian
            g.create_dataset("rng_misc", (2, 3), dtype=np.float64)
            g.attrs["rng_stored"] = 0

    def grow(self, ngrow: int, blobs: Any) -> None:
        super().grow(ngrow, blobs)
        with self.open("a") as f:
            g = f[self.name]
            g["accepted_steps"].resize(g["chain"].shape[0], axis=0)

    def save_step(self, state: Any, accepted: Any) -> None:
        self._check(state, accepted)
        with self.open("a") as f:
            g = f[self.name]
            it = int(g.attrs["iteration"])
            g["chain"][it, :, :] = state.coords
            g["log_prob"][it, :] = state.log_prob
            if state.blobs is not None:
                g["blobs"][it, :] = state.blobs
            g["accepted_steps"][it, :] = np.asarray(accepted, dtype=bool)
            _, keys, pos, has_gauss, cached = state.random_state
            row = (it + 1) % 2
            g["rng_keys"][row, :] = np.asarray(keys, dtype=np.uint32)
            g["rng_misc"][row, :] = [pos, has_gauss, cached]
            self._commit(g, it + 1)

    @staticmethod
    def _commit(group: Any, iteration: int) -> None:
        """The one write that makes a step part of the run (tests interrupt the run here)."""
        group.attrs["rng_stored"] = 1
        group.attrs["iteration"] = iteration

    @property
    def accepted(self) -> FloatArray:
        with self.open() as f:
            g = f[self.name]
            it = int(g.attrs["iteration"])
            return np.asarray(g["accepted_steps"][:it], dtype=float).sum(axis=0)

    @property
    def random_state(self) -> Any:
        with self.open() as f:
            g = f[self.name]
            if not int(g.attrs.get("rng_stored", 0)):
                return None
            row = int(g.attrs["iteration"]) % 2
            keys = np.asarray(g["rng_keys"][row], dtype=np.uint32)
            pos, has_gauss, cached = (float(v) for v in g["rng_misc"][row])
        return ("MT19937", keys, int(pos), int(has_gauss), cached)

    # ---------------------------------------------------------------- configuration
    def is_bayesmap(self) -> bool:
        """True for a file written by :class:`RunBackend` (it has per-step acceptance and a
        configuration)."""
        with self.open() as f:
            g = f[self.name]
            return "accepted_steps" in g and CONFIG_ATTR in g.attrs

    def write_config(self, config: Mapping[str, Any]) -> None:
        with self.open("a") as f:
            f[self.name].attrs[CONFIG_ATTR] = json.dumps(config, sort_keys=True)

    def read_config(self) -> dict[str, Any] | None:
        with self.open() as f:
            v = f[self.name].attrs.get(CONFIG_ATTR)
        if v is None:
            return None
        try:
            out = json.loads(v)
        except (TypeError, ValueError):
            return None
        return out if isinstance(out, dict) else None


def existing_group(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is an HDF5 file that holds an emcee group."""
    import h5py

    try:
        with h5py.File(os.fspath(path), "r") as f:
            return "mcmc" in f
    except OSError:
        return False


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts to ``{"a.b.c": value}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def config_mismatch(stored: Mapping[str, Any], now: Mapping[str, Any]) -> list[str]:
    """Fields that differ between two configurations, as ``"field: stored X; this run Y"``."""
    a, b = flatten(stored), flatten(now)
    out = []
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b or a[key] != b[key]:
            out.append(f"{key}: stored {a[key]!r}" if key in a else f"{key}: not stored")
            out[-1] += f"; this run {b[key]!r}" if key in b else "; absent in this run"
    return out
