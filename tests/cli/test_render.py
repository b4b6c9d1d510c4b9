"""Tests of sphcli.render (rasteriser, colour maps, writers, render/plot commands).

Golden images live in tests/snapshots/render_*.png|gif (64x48, tiny). They are compared
with a tolerance: mean absolute difference < 1 grey level, and max absolute difference
<= 16 for the PNG and <= 64 for the GIF (GIF palettes are chosen by Pillow's quantiser
and may move a few edge pixels between Pillow versions).

Regenerate them ON PURPOSE (and say why in the commit) with either of

    SPHCLI_REGEN=1 python -m pytest -q tests/cli/test_render.py      (what `make regen` runs)
    python -m tests.cli.test_render --regen
"""

from __future__ import annotations

import math
import os
import sys
import tracemalloc
from pathlib import Path

import h5py
import imageio.v3 as iio
import numpy as np
import pytest

from sphcli.core import Frame
from sphcli.errors import InputError
from sphcli.io.h5md import H5MDWriter, RunInfo
from sphcli.io.reader import Trajectory
from sphcli.render import api, colormaps, raster, text
from sphcli.render import file as render_file_module
from sphcli.render.writer import has_ffmpeg
from tests.helpers import invoke_caught

SNAPSHOTS = Path(__file__).resolve().parents[1] / "snapshots"
REGEN = os.environ.get("SPHCLI_REGEN") == "1"


# --- fixtures -----------------------------------------------------------------------------
def make_trajectory(path, n_frames=4, n=60, domain=(64.0, 48.0), seed=3, radius=1.5,
                    rectangles=((44.0, 0.0, 54.0, 10.0),), circles=((16.0, 34.0, 5.0),),
                    observables=("kinetic_energy", "mean_density")):
    """A small deterministic sphcli trajectory (fluid only)."""
    info = RunInfo(model="ddr", scenario_toml="[simulation]\n", seed=seed, threads=1,
                   domain_size=domain, particle_radius=radius,
                   rectangles=np.asarray(rectangles, dtype=float).reshape(-1, 4),
                   circles=np.asarray(circles, dtype=float).reshape(-1, 3))
    w = H5MDWriter(path, info, n, ["velocity", "density", "pressure"], list(observables),
                   compression="none", force=True)
    rng = np.random.default_rng(seed)
    pos = rng.uniform((4.0, 4.0), (domain[0] - 4.0, domain[1] * 0.6), size=(n, 2))
    for k in range(n_frames):
        vel = rng.normal(scale=0.8, size=(n, 2))
        pos = pos + vel
        w.write(Frame(step=10 * k, time=0.5 * k, position=pos,
                      fields={"velocity": vel, "density": 8.0 + 4.0 * rng.random(n),
                              "pressure": rng.normal(size=n)},
                      observables={"kinetic_energy": float(0.5 * (vel ** 2).sum()),
                                   "mean_density": 10.0 + 0.1 * k}))
    w.finish("completed")
    return Path(path)


def add_walls(path, m=12):
    """Append a second particle group "walls" (same frames) with h5py."""
    with h5py.File(path, "a") as f:
        fl = f["particles/fluid/position"]
        nf = fl["value"].shape[0]
        g = f.create_group("particles/walls/position")
        g["step"] = fl["step"][()]
        g["time"] = fl["time"][()]
        xy = np.zeros((nf, m, 3), dtype=np.float32)
        xy[:, :, 0] = np.linspace(2.0, 62.0, m)
        xy[:, :, 1] = 1.0
        g["value"] = xy


@pytest.fixture(scope="module")
def traj(tmp_path_factory):
    return make_trajectory(tmp_path_factory.mktemp("traj") / "t.h5")


def cli():
    """The real main group if it already has our commands, else a group like it."""
    import click

    from sphcli.cli import SphcliGroup, main
    from sphcli.cli.render_cmds import plot_command, render_command

    if "render" in main.commands and "plot" in main.commands:
        return main

    @click.group(cls=SphcliGroup)
    def group():
        pass

    group.add_command(render_command)
    group.add_command(plot_command)
    return group


def invoke(*args):
    return invoke_caught(*args, command=cli())


def blank(h, w):
    return np.zeros((h, w, 3), dtype=np.float32)


# --- raster kernels -----------------------------------------------------------------------
def test_single_particle_lights_expected_block_only():
    img = blank(48, 64)
    # centre of pixel (row 27, col 10), radius 2 px: the 5x5 block around it minus corners
    raster.splat_discs(img, np.array([10.5]), np.array([27.5]), 2.0,
                       np.ones((1, 3), dtype=np.float32), 1.0)
    lit = img[..., 0] > 0
    expect = np.zeros((48, 64), dtype=bool)
    expect[25:30, 8:13] = True
    for i, j in [(25, 8), (25, 12), (29, 8), (29, 12)]:
        expect[i, j] = False  # nearest point of a corner pixel is 2.12 px away
    assert np.array_equal(lit, expect)
    core = img[26:29, 9:12, 0]
    assert np.allclose(core[1, :], 1.0) and np.allclose(core[:, 1], 1.0)  # fully covered
    assert 0.95 < core[0, 0] < 1.0           # far corner (9, 26) is 2.12 px out: partial
    assert img[..., 0].sum() == pytest.approx(math.pi * 4.0, rel=1e-5)


def test_world_position_maps_to_pixel_y_up():
    scene = api.Scene(size=(64, 48), domain_size=(64.0, 48.0), radius=0.4,
                      show_label=False, show_box=False)
    bg = scene.frame(0, 0.0, [])
    img = scene.frame(0, 0.0, [(np.array([[10.5, 20.5]]), np.zeros((1, 3)))])
    changed = np.argwhere(np.any(img != bg, axis=-1))
    # world y = 20.5 in a 48-high domain is 27.5 px from the top: row 27
    assert changed.tolist() == [[27, 10]]
    assert (img[27, 10] < bg[27, 10]).all()


def test_antialiased_disc_total_intensity_equals_area():
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(400):
        r = rng.uniform(0.7, 5.0)
        cx, cy = 16.0 + rng.random(), 16.0 + rng.random()
        img = blank(32, 32)
        raster.splat_discs(img, np.array([cx]), np.array([cy]), r,
                           np.ones((1, 3), dtype=np.float32), 1.0)
        worst = max(worst, abs(img[..., 0].sum() / (math.pi * r * r) - 1.0))
    assert worst < 0.05
    assert worst < 1e-4  # analytic coverage: exact up to float32 rounding


def test_disc_pixel_coverage_matches_supersampling():
    img = blank(10, 10)
    cx, cy, r = 4.3, 5.6, 2.2
    raster.splat_discs(img, np.array([cx]), np.array([cy]), r,
                       np.ones((1, 3), dtype=np.float32), 1.0)
    g = (np.arange(64) + 0.5) / 64
    for i in range(2, 9):
        for j in range(1, 8):
            x, y = np.meshgrid(j + g, i + g)
            ref = ((x - cx) ** 2 + (y - cy) ** 2 <= r * r).mean()
            assert abs(img[i, j, 0] - ref) < 0.02


def test_fill_rect_exact_coverage():
    img = blank(8, 8)
    raster.fill_rect(img, 1.5, 2.0, 4.0, 3.25, np.ones(3), 1.0)
    assert img[2, 1, 0] == pytest.approx(0.5 * 1.0)
    assert img[3, 2, 0] == pytest.approx(0.25)
    assert img[..., 0].sum() == pytest.approx(2.5 * 1.25)


# --- scene layout -------------------------------------------------------------------------
def test_box_border_and_obstacles_where_they_should_be():
    scene = api.Scene(size=(64, 48), domain_size=(64.0, 48.0),
                      rectangles=np.array([[40.0, 0.0, 50.0, 10.0]]),
                      circles=np.array([[20.0, 30.0, 5.0]]), radius=1.0, show_label=False)
    img = scene.frame(0, 0.0, []).astype(int)
    box = colormaps.to_uint8(api.BOX_COLOR)
    obstacle = colormaps.to_uint8(api.OBSTACLE_COLOR)
    white = colormaps.to_uint8(api.DOMAIN_BG)
    for (i, j) in [(0, 30), (47, 20), (20, 0), (20, 63), (0, 0), (47, 63)]:
        assert (img[i, j] == box).all(), (i, j)
    # rectangle: world x 40..50, y 0..10 -> columns 40..49, rows 38..47 (row 47 is border)
    assert (img[38:47, 40:50] == obstacle).all()
    assert (img[38:47, 39] == white).all() and (img[38:47, 50] == white).all()
    assert (img[37, 40:50] == white).all()
    # circle: centre world (20, 30) -> pixel centre (20, 18), radius 5 px
    assert (img[15:22, 18:23] == obstacle).all()
    assert (img[18, 26] == white).all() and (img[18, 14] == white).all()
    assert (img[12, 20] == white).all() and (img[24, 20] == white).all()
    assert (img[5, 5] == white).all()


def test_aspect_ratio_kept_letterbox():
    lay = api.make_layout((640, 480), (200.0, 100.0))
    assert lay.drawn == pytest.approx((0.0, 80.0, 640.0, 400.0))
    scene = api.Scene(size=(640, 480), domain_size=(200.0, 100.0), radius=1.0,
                      show_label=False)
    img = scene.frame(0, 0.0, []).astype(int)
    surround = colormaps.to_uint8(api.SURROUND)
    box = colormaps.to_uint8(api.BOX_COLOR)
    white = colormaps.to_uint8(api.DOMAIN_BG)
    assert (img[:80] == surround).all() and (img[400:] == surround).all()
    assert (img[80:82, :] == box).all() and (img[398:400, :] == box).all()   # 2 px at 640x480
    assert (img[82:398, 0:2] == box).all() and (img[82:398, 638:640] == box).all()
    assert (img[82:398, 2:638] == white).all()
    # tall domain: pillarbox, centred horizontally
    lay = api.make_layout((640, 480), (50.0, 100.0))
    assert lay.drawn == pytest.approx((200.0, 0.0, 440.0, 480.0))


def test_colormap_endpoints_and_lightness():
    lut = colormaps.lut()
    assert lut.shape == (256, 3)
    assert np.allclose(lut[0], colormaps.CONTROL_POINTS[0], atol=1e-6)
    assert np.allclose(lut[-1], colormaps.CONTROL_POINTS[-1], atol=1e-6)
    values = np.array([2.0, 6.0, -5.0, 99.0, np.nan, 4.0])
    out = np.empty((6, 3), dtype=np.float32)
    raster.map_scalar(values, 2.0, 6.0, lut, np.asarray(colormaps.NAN_COLOR, np.float32), out)
    assert np.allclose(out[0], lut[0]) and np.allclose(out[2], lut[0])
    assert np.allclose(out[1], lut[-1]) and np.allclose(out[3], lut[-1])
    assert np.allclose(out[4], colormaps.NAN_COLOR)
    assert np.allclose(out[5], lut[128])
    # dark purple -> yellow, lightness strictly increasing (perceptually ordered)
    assert colormaps.to_uint8(lut[0]).tolist() == [79, 10, 85]
    assert colormaps.to_uint8(lut[-1]).tolist() == [236, 240, 68]
    lightness = colormaps.srgb_to_lab(lut.astype(float))[:, 0]
    assert np.all(np.diff(lightness) > 0)
    assert np.abs(colormaps.derive_control_points() - colormaps.CONTROL_POINTS).max() < 2e-3


def test_colorbar_shows_range_colors():
    scene = api.Scene(size=(160, 120), domain_size=(100.0, 100.0), radius=1.0,
                      value_range=(0.0, 1.0), colorbar_title="speed", show_label=False)
    img = scene.frame(0, 0.0, []).astype(int)
    lut8 = colormaps.to_uint8(colormaps.lut()).astype(int)
    # the bar is the column band right of the domain whose pixels are LUT colours
    x = scene.layout.strip_x + 2 + 1
    col = img[:, x]
    top = next(i for i in range(120) if np.abs(col[i] - lut8[-1]).max() <= 2)
    bottom = max(i for i in range(120) if np.abs(col[i] - lut8[0]).max() <= 2)
    assert top < bottom
    assert scene.layout.drawn[2] <= scene.layout.strip_x


def test_font_glyphs_and_format():
    m = text.text_mask("t=1.5")
    assert m.shape == (5, 19)
    assert text.text_size("abc", 2) == (22, 10)
    assert text.format_value(1234.0) == "1.23e3"
    assert text.format_value(-0.00045) == "-0.00045"
    assert text.format_value(1.2e-5) == "1.2e-5"
    assert text.fit_text("density", 12) == "de."


# --- golden images ------------------------------------------------------------------------
def _compare(got: np.ndarray, golden: Path, max_tol: int):
    if REGEN or not golden.exists():
        if not REGEN:
            pytest.fail(f"missing snapshot {golden}; regenerate with SPHCLI_REGEN=1")
        return
    ref = iio.imread(golden, index=None) if golden.suffix == ".gif" else iio.imread(golden)
    assert got.shape == ref.shape
    diff = np.abs(got.astype(int) - ref.astype(int))
    assert diff.mean() < 1.0, diff.mean()
    assert diff.max() <= max_tol, diff.max()


def _golden_png(tmp: Path) -> Path:
    src = make_trajectory(tmp / "g.h5")
    out = (SNAPSHOTS / "render_speed.png") if REGEN else tmp / "speed.png"
    api.render_file(src, out, frame=-1, color_by="speed", size=(64, 48), force=True,
                    progress=False)
    return out


def _golden_gif(tmp: Path) -> Path:
    src = make_trajectory(tmp / "g.h5")
    add_walls(src)
    out = (SNAPSHOTS / "render_group.gif") if REGEN else tmp / "group.gif"
    api.render_file(src, out, color_by="group", size=(64, 48), fps=10, force=True,
                    progress=False)
    return out


def test_golden_png(tmp_path):
    out = _golden_png(tmp_path)
    _compare(iio.imread(out), SNAPSHOTS / "render_speed.png", 16)


def test_golden_gif_frames_size_loop(tmp_path):
    out = _golden_gif(tmp_path)
    frames = iio.imread(out, index=None)
    assert frames.shape == (4, 48, 64, 3)
    meta = iio.immeta(out)
    assert meta["loop"] == 0
    assert meta["duration"] == 100  # ms = 1000 / fps
    _compare(frames, SNAPSHOTS / "render_group.gif", 64)
    # fluid drawn in the water blue, walls in the second palette colour
    blue = colormaps.to_uint8(colormaps.WATER_BLUE).astype(int)
    wall = colormaps.to_uint8(colormaps.GROUP_PALETTE[1]).astype(int)
    px = frames[-1].reshape(-1, 3).astype(int)
    assert (np.abs(px - blue).max(axis=1) <= 6).sum() > 20
    assert (np.abs(px - wall).max(axis=1) <= 6).sum() > 5


# --- command line -------------------------------------------------------------------------
def test_cli_gif_png_dir_and_single_frame(traj, tmp_path):
    r = invoke("render", traj, "-o", tmp_path / "a.gif", "--size", "64x48", "--quiet")
    assert r.exit_code == 0, r.output
    assert iio.improps(tmp_path / "a.gif").shape == (4, 48, 64, 3)
    r = invoke("render", traj, "-o", f"{tmp_path}/frames/", "--format", "png", "--size",
               "64x48", "--color-by", "density", "--quiet")
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in (tmp_path / "frames").iterdir())
    assert names == [f"frame_{k:05d}.png" for k in range(4)]
    r = invoke("render", traj, "-o", tmp_path / "last.png", "--frame", "-1", "--size", "80x60",
               "--color-by", "velocity", "--range", "0,2")
    assert r.exit_code == 0, r.output
    assert r.stdout.strip() == f"wrote {tmp_path / 'last.png'} (1 frame, 80x60, range 0..2)"
    assert iio.imread(tmp_path / "last.png").shape == (60, 80, 3)
    r = invoke("render", traj, "-o", tmp_path / "s.gif", "--color-by", "speed", "--size",
               "64x48", "--fps", "30", "--every", "2", "--quiet")
    assert r.exit_code == 0, r.output
    assert iio.improps(tmp_path / "s.gif").n_images == 2
    assert iio.immeta(tmp_path / "s.gif")["duration"] == 30  # 33.3 ms, GIF centiseconds


def test_cli_refuses_existing_output_unless_force(traj, tmp_path):
    out = tmp_path / "x.png"
    out.write_bytes(b"keep me")
    r = invoke("render", traj, "-o", out, "--frame", "0", "--size", "64x48")
    assert r.exit_code == 2
    assert r.stderr == f"error: {out}: output exists; pass --force to overwrite it\n"
    assert out.read_bytes() == b"keep me"
    r = invoke("render", traj, "-o", out, "--frame", "0", "--size", "64x48", "--force", "-q")
    assert r.exit_code == 0, r.output
    assert iio.imread(out).shape == (48, 64, 3)
    assert not list(tmp_path.glob(".*partial*"))
    # a frame directory with frames in it is refused too; --force drops stale frames
    d = tmp_path / "frames"
    d.mkdir()
    (d / "frame_00099.png").write_bytes(b"old")
    r = invoke("render", traj, "-o", d, "--format", "png", "--size", "64x48", "-q")
    assert r.exit_code == 2 and "output exists" in r.stderr
    r = invoke("render", traj, "-o", d, "--format", "png", "--size", "64x48", "-q", "--force")
    assert r.exit_code == 0
    assert sorted(p.name for p in d.iterdir()) == [f"frame_{k:05d}.png" for k in range(4)]


def test_cli_bad_inputs(traj, tmp_path):
    noth5 = tmp_path / "notes.h5"
    noth5.write_text("hello\n")
    r = invoke("render", noth5, "-o", tmp_path / "a.gif")
    assert r.exit_code == 2
    assert r.stderr == f"error: {noth5}: not an HDF5 file (or truncated/corrupt)\n"

    nopos = tmp_path / "nopos.h5"
    with h5py.File(nopos, "w") as f:
        f.create_group("h5md")
        f.create_group("parameters")
        f.create_dataset("particles/fluid/velocity/value", data=np.zeros((1, 3, 3)))
    r = invoke("render", nopos, "-o", tmp_path / "b.gif")
    assert r.exit_code == 2
    assert r.stderr == f"error: {nopos}: missing dataset particles/fluid/position/value\n"

    r = invoke("render", traj, "-o", tmp_path / "c.gif", "--color-by", "vorticity")
    assert r.exit_code == 2
    assert r.stderr == (f"error: {traj}: unknown field 'vorticity' for --color-by (available: "
                        "uniform, group, speed, density, position, pressure, velocity)\n")

    blocker = tmp_path / "file"
    blocker.write_text("")
    r = invoke("render", traj, "-o", blocker / "d.gif")
    assert r.exit_code == 2
    assert r.stderr == (f"error: {blocker / 'd.gif'}: cannot write output "
                        f"({blocker} is not a directory)\n")
    r = invoke("render", traj, "-o", "/proc/sphcli-render-test/x.gif")
    assert r.exit_code == 2 and len(r.stderr.splitlines()) == 1
    assert r.stderr.startswith("error: /proc/sphcli-render-test/x.gif: cannot write output (")

    r = invoke("render", traj, "-o", tmp_path / "e.gif", "--size", "640by480")
    assert r.exit_code == 2
    assert ("Error: Invalid value for '--size': expected WIDTHxHEIGHT in pixels "
            "(e.g. 640x480), got '640by480'") in r.stderr.splitlines()
    r = invoke("render", traj, "-o", tmp_path / "e.gif", "--size", "4x4")
    assert r.exit_code == 2 and "between 16 and 8192 pixels, got 4x4" in r.stderr

    r = invoke("render", traj, "-o", tmp_path / "f.webm")
    assert r.exit_code == 2
    assert r.stderr.startswith(f"error: {tmp_path / 'f.webm'}: cannot tell the output format")

    r = invoke("render", traj, "-o", tmp_path / "g.png", "--frame", "9")
    assert r.exit_code == 2
    assert r.stderr == f"error: {traj}: frame 9 out of range (file has 4 frames)\n"

    r = invoke("render", tmp_path / "missing.h5", "-o", tmp_path / "h.gif")
    assert r.exit_code == 2 and r.stderr == f"error: {tmp_path / 'missing.h5'}: no such file\n"
    assert not (tmp_path / "h.gif").exists() and not (tmp_path / "c.gif").exists()


@pytest.mark.skipif(has_ffmpeg(), reason="imageio-ffmpeg is installed")
def test_cli_mp4_needs_imageio_ffmpeg(traj, tmp_path):
    r = invoke("render", traj, "-o", tmp_path / "a.mp4")
    assert r.exit_code == 2
    assert r.stderr == "error: mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg)\n"


@pytest.mark.skipif(not has_ffmpeg(), reason="imageio-ffmpeg not installed")
def test_mp4_when_ffmpeg_available(traj, tmp_path):  # pragma: no cover - optional
    res = api.render_file(traj, tmp_path / "a.mp4", size=(64, 48), progress=False)
    assert res.frames == 4 and (tmp_path / "a.mp4").stat().st_size > 0


def test_gif_subsampled_with_note(tmp_path, monkeypatch, capsys):
    src = make_trajectory(tmp_path / "ten.h5", n_frames=10, n=10)
    monkeypatch.setattr(render_file_module, "GIF_MAX_FRAMES", 4)
    res = api.render_file(src, tmp_path / "a.gif", size=(32, 24), progress=False)
    assert capsys.readouterr().err == ("note: 10 frames; rendering every 3rd (GIF keeps all "
                                       "frames in memory; --every overrides)\n")
    assert res.frames == 4 and res.every == 3
    assert iio.improps(tmp_path / "a.gif").n_images == 4
    res = api.render_file(src, tmp_path / "b.gif", size=(32, 24), every=1, progress=False)
    assert res.frames == 10 and capsys.readouterr().err == ""


def test_cli_plot(traj, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "obs.png"
    r = invoke("plot", traj, "-o", out)
    assert r.exit_code == 0, r.output
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[0] > 200
    r = invoke("plot", traj, "-o", out)
    assert r.exit_code == 2 and r.stderr == f"error: {out}: output exists; pass --force to overwrite it\n"
    r = invoke("plot", traj, "-o", out, "--observable", "enstrophy", "--force")
    assert r.exit_code == 2
    assert r.stderr == (f"error: {traj}: no observable 'enstrophy' "
                        "(has: kinetic_energy, mean_density)\n")


def test_plot_without_matplotlib(traj, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    monkeypatch.setitem(sys.modules, "matplotlib.backends.backend_agg", None)
    r = invoke("plot", traj, "-o", tmp_path / "obs.png")
    assert r.exit_code == 2
    assert r.stderr == "error: plot needs matplotlib (pip install 'sphcli[plot]')\n"


# --- streaming ----------------------------------------------------------------------------
def test_png_frames_read_one_frame_at_a_time(tmp_path, monkeypatch):
    src = make_trajectory(tmp_path / "many.h5", n_frames=12, n=30)
    calls = []
    original = Trajectory.read

    def spy(self, name, frame, group="fluid"):
        out = original(self, name, frame, group)
        calls.append((name, frame, out.shape))
        return out

    monkeypatch.setattr(Trajectory, "read", spy)
    api.render_file(src, tmp_path / "frames", fmt="png", color_by="density", size=(32, 24),
                    progress=False)
    # every read returns one frame of one field ([N] or [N, 2]), never a stack of frames
    assert all(shape[0] == 30 and len(shape) <= 2 for _, _, shape in calls)
    # range pass: density per frame; render pass: position + density per frame
    assert [c[1] for c in calls if c[0] == "position"] == list(range(12))
    assert [c[1] for c in calls if c[0] == "density"] == list(range(12)) * 2
    assert len(list((tmp_path / "frames").glob("frame_*.png"))) == 12


def test_png_frames_memory_bounded(tmp_path):
    def peak(n_frames):
        src = make_trajectory(tmp_path / f"m{n_frames}.h5", n_frames=n_frames, n=400)
        api.render_file(src, tmp_path / f"warm{n_frames}", fmt="png", size=(64, 48),
                        frame=0, progress=False)
        tracemalloc.start()
        api.render_file(src, tmp_path / f"f{n_frames}", fmt="png", color_by="speed",
                        size=(64, 48), progress=False)
        peak_bytes = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return peak_bytes

    small, large = peak(4), peak(32)
    # 28 more frames of 400 particles would add >= 28 * 400 * 3 * 4 B = 134 kB if kept
    assert large < small + 100_000, (small, large)


def test_frame_renderer_streams_and_caps_gif(tmp_path):
    kw = dict(domain_size=(10.0, 10.0), particle_radius=0.5, size=(32, 32))
    pos = np.array([[2.0, 2.0], [5.0, 5.0]])
    with api.FrameRenderer(tmp_path / "frames", fmt="png", color_by="density",
                           value_range=(0.0, 1.0), **kw) as fr:
        for k in range(3):
            fr.add(k, float(k), pos + k, {"density": np.array([0.0, 1.0])})
    assert fr.result.frames == 3 and fr.result.value_range == (0.0, 1.0)
    assert len(list((tmp_path / "frames").iterdir())) == 3

    fr = api.FrameRenderer(tmp_path / "a.gif", max_gif_frames=4, **kw)
    for k in range(10):
        fr.add(k, float(k), pos + 0.3 * k, {})
    res = fr.close()
    assert res.frames == 3 and res.every == 4          # kept frames 0, 4, 8
    assert iio.improps(tmp_path / "a.gif").n_images == 3

    with pytest.raises(InputError, match="unknown field 'vort'"):
        api.FrameRenderer(tmp_path / "b.gif", color_by="vort", fields=["velocity"], **kw)

    fr = api.FrameRenderer(tmp_path / "last.png", color_by="speed", **kw)
    fr.add(0, 0.0, pos, {"velocity": np.array([[1.0, 0.0], [0.0, 3.0]])})
    fr.add(1, 1.0, pos, {"velocity": np.array([[1.0, 0.0], [0.0, 3.0]])})
    res = fr.close()
    assert res.value_range == pytest.approx((1.0, 3.0)) and res.frames == 1
    assert iio.imread(tmp_path / "last.png").shape == (32, 32, 3)


def test_last_frame_and_contact_sheet(traj, tmp_path, capsys):
    out = api.render_last_frame(traj, tmp_path / "last.png", (64, 48))
    assert iio.imread(out).shape == (48, 64, 3)
    sheet = api.contact_sheet([traj, traj, tmp_path / "gone.h5"], ["k=0.05", "k=0.1", "bad"],
                              tmp_path / "sheet.png", tile=(80, 60))
    img = iio.imread(sheet)
    assert img.shape == (2 * 60 + 3 * 2, 2 * 80 + 3 * 2, 3)
    assert "gone.h5: no such file (contact sheet tile left empty)" in capsys.readouterr().err
    with pytest.raises(InputError, match="output exists"):
        api.contact_sheet([traj], ["a"], sheet, tile=(80, 60))


def _regen():
    import tempfile

    SNAPSHOTS.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        print(_golden_png(Path(tmp)))
        print(_golden_gif(Path(tmp)))


if __name__ == "__main__":
    if "--regen" in sys.argv[1:]:
        REGEN = True
        _regen()
    else:
        print(__doc__)
