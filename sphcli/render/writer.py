"""Image and animation output (the only sphcli module that imports imageio).

Sinks take uint8 RGB frames [H, W, 3] one at a time:

* `PngSink`      one PNG; the last appended frame wins, written on close.
* `PngDirSink`   frame_00000.png, frame_00001.png, ... in a directory (bounded memory).
* `GifSink`      animated GIF, loops forever (loop=0), duration = 1000 / fps milliseconds.
                 imageio's pillow plugin keeps every frame until close; frames are
                 handed over palettised (``bits=8``, 1 byte per pixel), so callers cap
                 the frame count (see api.py).
* `Mp4Sink`      H.264 MP4 through imageio-ffmpeg, streamed (bounded memory).

File outputs are written to a hidden temporary file beside the target and renamed into
place on close, so an interrupted render never leaves a half-written file under the
target name, and an existing target (with --force) is only replaced by a complete one.
Existing outputs are refused unless `force`; unwritable paths raise InputError.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np

from sphcli.errors import InputError

FORMATS = ("png", "gif", "mp4")
FRAME_PATTERN = "frame_{:05d}.png"


def _cannot_write(path: Path, exc: OSError) -> InputError:
    reason = exc.strerror or str(exc)
    return InputError(f"{path}: cannot write output ({reason})")


def has_ffmpeg() -> bool:
    return importlib.util.find_spec("imageio_ffmpeg") is not None


def _check_ancestors(path: Path) -> None:
    """A file where a directory of the path should be -> InputError (clearer than EEXIST)."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{path}: cannot write output ({parent} is not a directory)")
            return


def _claim(path: Path, force: bool):
    """Claim the output name for this sink until it commits or aborts (io/h5md.py
    `claim_output`): a name another live process holds is refused ("in use"), with or
    without `force`; then an existing output is refused unless `force`."""
    from sphcli.io.h5md import OutputInUse, claim_output

    exists = f"{path}: output exists; pass --force to overwrite it"
    try:
        claim = claim_output(path)
    except OutputInUse:
        raise
    except InputError:
        if path.exists() and not force:
            raise InputError(exists) from None
        raise
    if path.exists() and not force:
        claim.release()
        raise InputError(exists)
    return claim


def _prepare_file(path: Path, force: bool):
    """Check the target, claim its name, create its directory, and probe a temporary
    file beside it. Returns (temporary file, claim)."""
    _check_ancestors(path)
    if path.is_dir():
        raise InputError(f"{path}: is a directory (give a file name, or --format png "
                         "for a directory of frames)")
    claim = _claim(path, force)
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb"):
            pass
    except OSError as exc:
        claim.release()
        raise _cannot_write(path, exc) from None
    return tmp, claim


class CloseOrAbort:
    """Context manager for outputs: close (commit) on success, abort (drop) on an error."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()


class _FileSink(CloseOrAbort):
    def __init__(self, path: Path, force: bool):
        self.path = Path(path)
        self.tmp, self._claim = _prepare_file(self.path, force)
        self.frames = 0
        self.files = [self.path]

    def _commit(self) -> None:
        try:
            os.replace(self.tmp, self.path)
        except OSError as exc:
            raise _cannot_write(self.path, exc) from None
        finally:
            self._claim.release()

    def abort(self) -> None:
        try:
            self.tmp.unlink()
        except OSError:
            pass
        self._claim.release()



class PngSink(_FileSink):
    """A single PNG; the last appended frame is written on close."""

    def __init__(self, path, force: bool = False):
        super().__init__(path, force)
        self._frame = None

    def append(self, frame: np.ndarray) -> None:
        self._frame = frame
        self.frames = 1

    def close(self) -> None:
        if self._frame is None:
            self.abort()
            raise InputError(f"{self.path}: no frame to write")
        write_png(self.tmp, self._frame)
        self._commit()


class GifSink(_FileSink):
    """Animated GIF through imageio's pillow plugin; loops forever."""

    def __init__(self, path, fps: float = 20.0, force: bool = False):
        super().__init__(path, force)
        import imageio.v3 as iio

        self.duration_ms = 1000.0 / float(fps)
        self._file = iio.imopen(self.tmp, "w", plugin="pillow", extension=".gif")

    def append(self, frame: np.ndarray) -> None:
        # bits=8: the plugin palettises each frame as it arrives (1 byte/pixel held).
        self._file.write(np.ascontiguousarray(frame), duration=self.duration_ms, loop=0,
                         bits=8, is_batch=False)
        self.frames += 1

    def close(self) -> None:
        if self.frames == 0:
            self.abort()
            raise InputError(f"{self.path}: no frame to write")
        try:
            self._file.close()
        except OSError as exc:
            self.abort()
            raise _cannot_write(self.path, exc) from None
        self._commit()

    def abort(self) -> None:
        try:
            self._file.images_to_write.clear()  # drop the frames without encoding them
            self._file.close()
        except Exception:
            pass
        super().abort()


class Mp4Sink(_FileSink):
    """H.264 MP4 streamed through imageio-ffmpeg (frames padded to even sizes)."""

    def __init__(self, path, fps: float = 20.0, force: bool = False):
        if not has_ffmpeg():
            raise InputError("mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg)")
        super().__init__(path, force)
        import imageio.v3 as iio

        try:
            self._file = iio.imopen(self.tmp, "w", plugin="FFMPEG")
            self._writer = self._file.legacy_get_writer(
                fps=float(fps), codec="libx264", pixelformat="yuv420p", macro_block_size=1,
                quality=8)
        except Exception as exc:
            super().abort()
            reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise InputError(f"{self.path}: cannot start the mp4 encoder ({reason})") from None

    def append(self, frame: np.ndarray) -> None:
        h, w = frame.shape[:2]
        if h % 2 or w % 2:
            frame = np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        self._writer.append_data(np.ascontiguousarray(frame))
        self.frames += 1

    def close(self) -> None:
        try:
            self._writer.close()
            self._file.close()
        except OSError as exc:
            self.abort()
            raise _cannot_write(self.path, exc) from None
        self._commit()

    def abort(self) -> None:
        try:
            self._writer.close()
        except Exception:
            pass
        super().abort()


class PngDirSink:
    """One PNG per frame in a directory: frame_00000.png, frame_00001.png, ..."""

    def __init__(self, directory, force: bool = False):
        self.path = Path(directory)
        _check_ancestors(self.path)
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"{self.path}: exists and is not a directory")
        self._claim = _claim(self.path, force=True)  # the directory's name; released on close
        old = sorted(self.path.glob("frame_*.png")) if self.path.is_dir() else []
        if old and not force:
            self._claim.release()
            raise InputError(f"{self.path}: output exists (holds {old[0].name} ...); "
                             "pass --force to overwrite it")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            probe = self.path / f".probe-{os.getpid()}"
            with open(probe, "wb"):
                pass
            probe.unlink()
            for f in old:  # --force: no stale frames from a longer earlier render
                f.unlink()
        except OSError as exc:
            self._claim.release()
            raise _cannot_write(self.path, exc) from None
        self.frames = 0
        self.files: list[Path] = []

    def append(self, frame: np.ndarray) -> None:
        target = self.path / FRAME_PATTERN.format(self.frames)
        try:
            write_png(target, frame)
        except OSError as exc:
            raise _cannot_write(target, exc) from None
        self.files.append(target)
        self.frames += 1

    def close(self) -> None:
        self._claim.release()

    def abort(self) -> None:
        self._claim.release()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()


def write_png(path, frame: np.ndarray) -> None:
    """Write one uint8 RGB frame as PNG (no existence checks). zlib level 3: half the
    time of the default 6 for rendered frames, files within 1 % of the size."""
    import imageio.v3 as iio

    iio.imwrite(Path(path), np.ascontiguousarray(frame), extension=".png", compress_level=3)


def save_png(path, frame: np.ndarray, force: bool = False) -> Path:
    """Write one PNG with the usual checks (refuse existing, atomic replace)."""
    sink = PngSink(path, force=force)
    sink.append(frame)
    sink.close()
    return sink.path


def open_sink(out, fmt: str, fps: float = 20.0, force: bool = False):
    """Sink for `fmt` in ("png", "png-dir", "gif", "mp4")."""
    if fmt == "png":
        return PngSink(out, force=force)
    if fmt == "png-dir":
        return PngDirSink(out, force=force)
    if fmt == "gif":
        return GifSink(out, fps=fps, force=force)
    if fmt == "mp4":
        return Mp4Sink(out, fps=fps, force=force)
    raise InputError(f"{out}: unknown output format '{fmt}' (use png, gif or mp4)")
