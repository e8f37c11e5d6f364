"""Bus load of servo cycles on CAN channels: worst-case frame lengths and the highest rate.

Frame lengths are worst-case bit stuffing (Davis et al., 2007): a classical frame with
an 11-bit identifier and ``n`` data bytes is ``47 + 8n + floor((34 + 8n - 1) / 4)``
bits; with a 29-bit identifier, ``67 + 8n + floor((54 + 8n - 1) / 4)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from firmware_tools.model.hardware import ServoMap


def frame_bits(n_bytes: int, extended: bool = False) -> int:
    """Worst-case bits on the wire of a classical CAN data frame of ``n_bytes`` bytes."""
    if extended:
        return 67 + 8 * n_bytes + (54 + 8 * n_bytes - 1) // 4
    return 47 + 8 * n_bytes + (34 + 8 * n_bytes - 1) // 4


@dataclass(frozen=True)
class ChannelLoad:
    channel: str
    bitrate: int
    servos: int
    bits_per_cycle: int
    protocols: tuple[str, ...] = ()  # the protocols its servos speak (when known)

    @property
    def max_rate(self) -> float:
        """Highest command/reply cycle rate (Hz) the channel can carry."""
        return self.bitrate / self.bits_per_cycle if self.bits_per_cycle else float("inf")

    def load_at(self, rate: float) -> float:
        """Fraction of the channel's bitrate used at ``rate`` cycles/s."""
        return self.bits_per_cycle * rate / self.bitrate


def bus_load(servo_map: ServoMap, bits_per_servo: int | Sequence[int] | None = None
             ) -> list[ChannelLoad]:
    """Bits per cycle (a command and a reply per servo) against each channel's bitrate.

    ``bits_per_servo``: one figure for every servo, or one per joint (a mixed robot: each
    channel carries the frames of the protocols its own servos speak, 11-bit MIT frames
    and 29-bit CyberGear ones differ); default the MIT protocol's (an 8-byte command, a
    6-byte reply, 11-bit identifiers)."""
    n_joints = len(servo_map.joints)
    if bits_per_servo is None:
        per = [frame_bits(8) + frame_bits(6)] * n_joints
    elif isinstance(bits_per_servo, int):
        per = [bits_per_servo] * n_joints
    else:
        per = [int(b) for b in bits_per_servo]
        if len(per) != n_joints:
            raise ValueError(f"bits_per_servo: {len(per)} figures for {n_joints} joints")
    out = []
    for name, ch in servo_map.channels.items():
        joints = [j for j, (c, _) in enumerate(servo_map.joints) if c == name]
        protocols = tuple(dict.fromkeys(servo_map.protocol_of(j) for j in joints))
        out.append(ChannelLoad(name, ch.bitrate, len(joints), sum(per[j] for j in joints),
                               protocols))
    return out


def rate_problem(loads: list[ChannelLoad], rate: float) -> str | None:
    """Why ``rate`` does not fit (naming the channel and what to do), or None."""
    for ld in loads:
        if ld.max_rate < rate:
            speaks = f" {'+'.join(ld.protocols)}" if ld.protocols else ""
            return (f"--rate {rate:g} Hz: channel {ld.channel} carries at most {ld.max_rate:.0f}"
                    f" Hz ({ld.servos}{speaks} servos, {ld.bits_per_cycle} bits per cycle at "
                    f"{ld.bitrate} bit/s); spread the servos over more channels or lower the rate")
    return None
