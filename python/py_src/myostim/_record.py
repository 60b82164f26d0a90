"""Recordings (MCAP files written by ``--record``) as numpy arrays."""

from __future__ import annotations

import json
from os import PathLike
from typing import Any, Union

import numpy as np

from myostim import _native


def read_recording(path: Union[str, "PathLike[str]"]) -> dict[str, dict[str, np.ndarray]]:
    """Reads an MCAP recording written by myostim (or any MCAP file with JSON messages).

    Returns, per topic (``/knee/state``, ``/muscle/quadriceps/state``, ``/stim/pulses``,
    ``/safety/events``, …), a dict of 1-D numpy arrays of equal length, one value per
    message: ``log_time_ns`` (uint64, nanoseconds since the start of the run) and each
    field of the channel's JSON schema under its unit-carrying name (float64 for numbers
    and integers, NaN where a value is null; str arrays for text fields).

    Raises ``RecordingError`` for a file that is not a readable MCAP recording and
    ``FileError`` for one that cannot be read.
    """
    channels, _summary = _native._read_recording(path)
    return {
        topic: {
            name: values if isinstance(values, np.ndarray) else np.asarray(values, dtype=str)
            for name, values in fields.items()
        }
        for topic, fields in channels.items()
    }


def recording_info(path: Union[str, "PathLike[str]"]) -> dict[str, Any]:
    """The summary ``myostim record info --json`` prints: ``library``, ``metadata``
    (command, time base, …), ``messages`` and per channel its ``topic``, ``schema``,
    encodings, ``messages``, ``start_s``/``end_s`` (s) and ``fields``."""
    _channels, summary = _native._read_recording(path)
    return json.loads(summary)
