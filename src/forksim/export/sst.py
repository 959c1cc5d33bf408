"""Sufni's SST version 3 files: the raw-count recordings of its DAQ, written and read.

Layout (Sufni.app `docs/architecture/acquisition.md` at commit
01caa49a836bba45d6871dcfef2880c0c0c2e386; the app's parser `Sufni.Telemetry/SstV3Parser.cs` at
787367a1d88144052b88dd590b3292437a92b151), all little-endian:

    offset 0   3 bytes   magic "SST"
    offset 3   uint8     version, 3
    offset 4   uint16    sample rate, Hz (> 0)
    offset 6   2 bytes   padding (the DAQ's C struct aligns the next field to 8 bytes), zeros
    offset 8   int64     start time, Unix seconds (UTC)
    offset 16  N x 4     per sample: uint16 front (fork) count, uint16 rear (shock) count

There is no sample count: N = (file length - 16) / 4. A channel whose first count is 0xFFFF is
absent. Counts of a linear sensor are 12-bit (0..4095: the app clamps linear counts there).
"""

from __future__ import annotations

import os
import pathlib
import struct
from dataclasses import dataclass

import numpy as np

from forksim.errors import ForksimError

MAGIC = b"SST"
VERSION = 3
HEADER = struct.Struct("<3sBHHq")
HEADER_BYTES = HEADER.size  # 16
RECORD_BYTES = 4
#: A channel whose first count is this is absent (SstV3Parser.cs @ 787367a1).
ABSENT = 0xFFFF
#: Largest count of a linear sensor (the app clamps linear counts to 12 bits,
#: Sufni.Telemetry/MeasurementPreprocessor.cs @ 1e7125c88fb05166613e57da41eb77dfe6131465).
COUNT_MAX = 4095
RATE_MAX_HZ = 0xFFFF
#: The header's start time is a signed 64-bit integer of Unix seconds.
START_UNIX_S_MAX = 2 ** 63 - 1


class SstError(ForksimError, ValueError):
    """An SST file that is not what the format says, or a recording SST cannot hold."""


@dataclass(frozen=True)
class SstRecording:
    """One SST file's content: counts as uint16 arrays (None for an absent channel)."""

    rate_hz: int
    start_unix_s: int
    front: np.ndarray | None
    rear: np.ndarray | None

    @property
    def samples(self) -> int:
        ch = self.front if self.front is not None else self.rear
        return 0 if ch is None else int(ch.size)


def encode(rec: SstRecording) -> bytes:
    """The file's bytes: header, then front/rear pairs (an absent channel is ABSENT throughout)."""
    if not (isinstance(rec.rate_hz, (int, np.integer)) and 0 < rec.rate_hz <= RATE_MAX_HZ):
        raise SstError(f"SST sample rate must be an integer in 1..{RATE_MAX_HZ} Hz, got {rec.rate_hz!r}")
    if not 0 <= int(rec.start_unix_s) <= START_UNIX_S_MAX:
        raise SstError(f"SST start time must be in 0..{START_UNIX_S_MAX} Unix seconds (the header's int64), "
                       f"got {rec.start_unix_s}")
    n = rec.samples
    pairs = np.full((n, 2), ABSENT, dtype="<u2")
    for col, ch in ((0, rec.front), (1, rec.rear)):
        if ch is None:
            continue
        c = np.asarray(ch)
        if c.shape != (n,):
            raise SstError(f"SST front and rear channels must have the same samples, got {c.shape} and ({n},)")
        if c.size and (int(c.min()) < 0 or int(c.max()) > COUNT_MAX):
            raise SstError(f"SST counts must be in 0..{COUNT_MAX}, got {int(c.min())}..{int(c.max())}")
        pairs[:, col] = c
    return HEADER.pack(MAGIC, VERSION, int(rec.rate_hz), 0, int(rec.start_unix_s)) + pairs.tobytes()


def write(path, rec: SstRecording) -> pathlib.Path:
    """Write rec to path; the file appears whole or not at all (an existing one stays until then)."""
    path = pathlib.Path(path)
    data = encode(rec)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
        try:
            with open(tmp, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except OSError as exc:
        raise SstError(f"{path}: cannot write: {exc.strerror or exc}") from None
    return path


def decode(data: bytes, source: str = "SST data") -> SstRecording:
    """Parse an SST v3 file's bytes; SstError naming the first problem."""
    if len(data) < HEADER_BYTES:
        raise SstError(f"{source}: {len(data)} bytes, too short for the {HEADER_BYTES}-byte SST header")
    magic, version, rate, _pad, start = HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise SstError(f"{source}: not an SST file (magic {magic!r}, expected {MAGIC!r})")
    if version != VERSION:
        raise SstError(f"{source}: SST version {version}; only version {VERSION} is read")
    payload = len(data) - HEADER_BYTES
    if payload % RECORD_BYTES:
        raise SstError(f"{source}: length {len(data)} bytes is not {HEADER_BYTES} + {RECORD_BYTES} x samples "
                       f"({payload % RECORD_BYTES} bytes left over: cut short?)")
    if rate == 0:
        raise SstError(f"{source}: sample rate 0 Hz in the SST header")
    pairs = np.frombuffer(data, dtype="<u2", offset=HEADER_BYTES).reshape(-1, 2)
    front = pairs[:, 0].copy() if pairs.size and pairs[0, 0] != ABSENT else None
    rear = pairs[:, 1].copy() if pairs.size and pairs[0, 1] != ABSENT else None
    return SstRecording(rate_hz=int(rate), start_unix_s=int(start), front=front, rear=rear)


def read(path) -> SstRecording:
    """Read an SST v3 file."""
    path = pathlib.Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SstError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return decode(data, str(path))
