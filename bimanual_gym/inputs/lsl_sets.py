"""The Lab Streaming Layer stream sets of the package's interfaces, and which one an env takes.

An env takes the set whose streams feed exactly its action channels: the Myo armbands'
(:func:`~bimanual_gym.inputs.lsl.myo_streams`, the armband envs of 000) or 002's suit
(:func:`~bimanual_gym.inputs.mocap.mocap_streams`, ``CapRemoval-v0``). Choosing by the channels
rather than by the env's name or interface class keeps one source of truth: the streams'
channel lists, which :class:`~bimanual_gym.inputs.lsl.LslSource` checks against the env anyway.
An env whose action no set covers (e.g. the armbands plus a chest IMU of ``BinCarry-v0``, the
haptic devices) has none; ``bimanual-gym collect --source lsl`` then says which envs do.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from bimanual_gym.inputs.lsl import EMG_MODES, LslStream, myo_streams
from bimanual_gym.inputs.mocap import mocap_streams


@dataclass(frozen=True)
class LslStreamSet:
    """One interface's streams: ``streams(option)`` builds them from the text after ``lsl:``
    (``""`` for the default); ``options`` lists the valid texts."""

    interface: str
    streams: Callable[[str], tuple[LslStream, ...]]
    options: tuple[str, ...] = ("",)

    def channels(self) -> set[str]:
        return {c for s in self.streams(self.options[0]) for c in s.channels}


STREAM_SETS = (
    LslStreamSet("Myo armbands", lambda option: myo_streams(emg=option or "raw"), ("", *EMG_MODES)),
    LslStreamSet("Perception Neuron suit", lambda option: mocap_streams()),
)


def lsl_streams_for(action_names: Sequence[str], option: str = "") -> tuple[LslStream, ...] | None:
    """The streams of the set that feeds exactly ``action_names`` (an env's), built with
    ``option``; None when no set does. An option the set does not take is a ``ValueError``
    naming the ones it does."""
    wanted = set(action_names)
    for stream_set in STREAM_SETS:
        if stream_set.channels() == wanted:
            if option not in stream_set.options:
                valid = [f"lsl:{o}" for o in stream_set.options if o]
                takes = f"take {', '.join(valid)} or plain lsl" if valid else "take no option"
                raise ValueError(f"lsl:{option}: the {stream_set.interface} streams {takes}")
            return stream_set.streams(option)
    return None
