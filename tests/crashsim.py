"""Simulated crashes: record every write an HDF5 file receives, then rebuild the file as it
is on disk after any prefix of those writes.

A SIGKILL loses nothing the kernel already accepted and nothing after it, so the bytes on
disk after a kill are the file as it was plus the first W writes for some W. Replaying every
W (or a seeded sample) covers each moment of a run, including the middle of a metadata
flush, which real kills at random times almost never hit (a flush takes microseconds).

`record_appends()` records what the writer's `_DiskFile` (the file object under h5py's
file-object driver, through which sphcli writes every file) passes to the disk.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Recording:
    base: bytes = b""
    writes: list = field(default_factory=list)  # (offset, bytes) or (size, None) = truncate

    def __len__(self) -> int:
        return len(self.writes)

    def state_after(self, w: int, path: Path) -> Path:
        """Write the file as it is on disk after the first `w` writes to `path`."""
        buf = bytearray(self.base)
        for offset, data in self.writes[:w]:
            if data is None:
                del buf[offset:]
                buf.extend(b"\0" * max(0, offset - len(buf)))
                continue
            end = offset + len(data)
            if len(buf) < end:
                buf.extend(b"\0" * (end - len(buf)))
            buf[offset:end] = data
        path.write_bytes(bytes(buf))
        return path


@contextlib.contextmanager
def record_appends(monkeypatch):
    """Record the writes of every file the writer opens for appending inside the block
    (one recording per opening: a resumed run opens its file again). The skeleton, built
    under a temporary name and renamed into place, is each recording's base."""
    from sphcli.io import h5md

    recordings: list[Recording] = []

    class Recorder(h5md._DiskFile):
        def __init__(self, path):
            super().__init__(path)
            self.log = None
            if ".creating-" not in Path(path).name:
                rec = Recording(base=Path(path).read_bytes())
                recordings.append(rec)
                self.log = rec.writes

        def write(self, data):
            if self.log is not None and self.error is None:
                self.log.append((self.tell(), bytes(data)))
            return super().write(data)

        def truncate(self, size=None):
            size = self.tell() if size is None else size
            if self.log is not None and self.error is None:
                self.log.append((size, None))
            return super().truncate(size)

    with monkeypatch.context() as m:
        m.setattr(h5md, "_DiskFile", Recorder)
        yield recordings
