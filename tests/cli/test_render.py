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
        xy[:, :, 1] = 2.5  # a row above the box outline (drawn over particles)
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


def _srgb_lightness(rgb: np.ndarray) -> np.ndarray:
    """CIE L* of sRGB colours in [0, 1] (D65)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    y = lin @ np.array([0.2126729, 0.7151522, 0.0721750])
    f = np.where(y > (6 / 29) ** 3, np.cbrt(y), y / (3 * (6 / 29) ** 2) + 4 / 29)
    return 116 * f - 16


def test_colormap_is_viridis_from_the_library():
    lut = colormaps.lut()
    assert lut.shape == (256, 3) and lut.dtype == np.float32
    # viridis: #440154 -> #21918c -> #fde725
    assert colormaps.to_uint8(lut[0]).tolist() == [68, 1, 84]
    assert colormaps.to_uint8(lut[128]).tolist() == [33, 145, 140]
    assert colormaps.to_uint8(lut[-1]).tolist() == [253, 231, 37]
    assert np.all(np.diff(_srgb_lightness(lut)) > 0)     # ordered in lightness
    try:
        from matplotlib import colormaps as mpl_maps
    except ImportError:
        pass
    else:  # the same table as matplotlib's
        assert np.abs(mpl_maps["viridis"](np.linspace(0, 1, 256))[:, :3] - lut).max() < 1e-4
    values = np.array([2.0, 6.0, -5.0, 99.0, np.nan, 4.0])
    out = np.empty((6, 3), dtype=np.float32)
    raster.map_scalar(values, 2.0, 6.0, lut, np.asarray(colormaps.NAN_COLOR, np.float32), out)
    assert np.allclose(out[0], lut[0]) and np.allclose(out[2], lut[0])
    assert np.allclose(out[1], lut[-1]) and np.allclose(out[3], lut[-1])
    assert np.allclose(out[4], colormaps.NAN_COLOR)
    assert np.allclose(out[5], lut[128])


def test_colorbar_shows_range_colors():
    scene = api.Scene(size=(160, 120), domain_size=(100.0, 100.0), radius=1.0,
                      value_range=(0.0, 1.0), colorbar_title="speed", show_label=False)
    img = scene.frame(0, 0.0, []).astype(int)
    lut8 = colormaps.to_uint8(colormaps.lut()).astype(int)
    # the bar is the column band right of the domain whose pixels are LUT colours
    x = scene.layout.strip_x + scene.pad + 1
    col = img[:, x]
    top = next(i for i in range(120) if np.abs(col[i] - lut8[-1]).max() <= 2)
    bottom = max(i for i in range(120) if np.abs(col[i] - lut8[0]).max() <= 2)
    assert top < bottom
    assert scene.layout.drawn[2] <= scene.layout.strip_x


# --- ticks, text and units ----------------------------------------------------------------
def test_nice_ticks_are_round_1_2_5_steps():
    assert text.nice_ticks(0.0, 1.0) == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    assert text.nice_ticks(0.0, 22000.0) == pytest.approx([0, 5000, 10000, 15000, 20000])
    assert text.nice_ticks(4.07, 9.09) == pytest.approx([5, 6, 7, 8, 9])
    assert text.nice_ticks(-0.37, 0.41, 4) == pytest.approx([-0.2, 0.0, 0.2, 0.4])
    assert text.nice_ticks(998.2, 1003.9) == pytest.approx([999, 1000, 1001, 1002, 1003])
    rng = np.random.default_rng(5)
    for _ in range(300):
        lo = float(rng.normal(scale=10.0 ** rng.integers(-6, 7)))
        hi = lo + float(10.0 ** rng.uniform(-6, 7))
        n = int(rng.integers(2, 9))
        ticks = text.nice_ticks(lo, hi, n)
        assert 2 <= len(ticks) <= n, (lo, hi, n, ticks)
        span = hi - lo
        assert all(lo - 1e-9 * span <= t <= hi + 1e-9 * span for t in ticks)
        if ticks != [lo, hi]:
            step = (ticks[-1] - ticks[0]) / (len(ticks) - 1)
            mant = step / 10.0 ** math.floor(math.log10(step) + 1e-3)
            assert min(abs(mant - m) for m in (1, 2, 5)) < 1e-3, step
    assert text.nice_ticks(3.0, 3.0) == [3.0]
    assert text.tick_labels([0.0, 0.5, 1.0]) == ["0.0", "0.5", "1.0"]
    assert text.tick_labels([0, 5000, 10000]) == ["0", "5000", "10000"]
    assert text.tick_labels([0.0, 2e5, 4e5]) == ["0", "2e5", "4e5"]
    assert text.tick_labels([1e-4, 1.5e-4, 2e-4]) == ["1.0e-4", "1.5e-4", "2.0e-4"]
    assert text.tick_labels([-0.2, 0.0, 0.2]) == ["-0.2", "0.0", "0.2"]


def test_text_is_drawn_with_the_library_font():
    m = text.text_mask("t = 1.5 s", 14)
    assert m.dtype == np.float32 and m.max() > 0.9 and 0.0 < m.mean() < 0.5
    assert m.shape[0] == text.line_height(14) == text.text_mask("x", 14).shape[0]
    assert m.shape[1] == text.text_size("t = 1.5 s", 14)[0] > text.text_size("t", 14)[0]
    assert text.text_size("step 10", 28)[0] > 1.8 * text.text_size("step 10", 14)[0]
    rot = text.text_mask("ab", 14, rotate=True)
    assert rot.shape == text.text_mask("ab", 14).shape[::-1]
    # superscripts: "m^{-3}" is narrower than "m-3" and carries ink above the x-height
    assert text.text_size("m^{-3}", 14)[0] < text.text_size("m-3", 14)[0]
    assert text.unit_markup("kg m-3") == "kg m^{-3}"
    assert text.unit_markup("m s-1") == "m s^{-1}"
    assert text.unit_markup("m2 s-2") == "m^{2} s^{-2}"
    assert text.unit_markup("Pa") == "Pa"
    assert text.plain("kg m^{-3}") == "kg m-3"
    assert text.fit_text("density", 1000, 14) == "density"
    cut = text.fit_text("density [kg m^{-3}]", 40, 14)
    assert cut.endswith(".") and text.text_size(cut, 14)[0] <= 40
    img = np.zeros((10, 10, 3), dtype=np.float32)
    text.draw(img, np.ones((4, 4), np.float32), -2, 8, (1.0, 0.5, 0.0))   # clipped
    assert img[8:10, 0:2].tolist() == [[[1.0, 0.5, 0.0]] * 2] * 2 and img.sum() == 6.0
    assert text.format_value(1234.0) == "1.23e3"
    assert text.format_value(-0.00045) == "-0.00045"
    assert text.format_value(1.2e-5) == "1.2e-5"


WCSPH_UNITS = {"time": "s", "position": "m", "velocity": "m s-1", "density": "kg m-3",
               "pressure": "Pa"}


def test_units_label_the_colorbar_and_the_time():
    from sphcli.render import options, scene

    si = options.parse_units("time: s, position: m, velocity: m s-1, density: kg m-3, "
                             "pressure: Pa")
    assert si == WCSPH_UNITS
    assert options.parse_units("screen units: length as in the scenario, time in steps") == {}
    assert options.parse_units(None) is None and options.parse_units("") is None
    assert options._title("field", "pressure", si) == "pressure [Pa]"
    assert options._title("field", "speed", si) == "speed [m s^{-1}]"
    assert options._title("field", "density", si) == "density [kg m^{-3}]"
    assert options._title("field", "density", {}) == "density"      # screen units
    assert options._title("group", None, si) is None
    assert options.time_unit(si) == "s" and options.time_unit({}) == "steps"
    assert scene.time_label(1709, 0.5, "s")[0] == "step 1709  t = 0.5 s"
    assert scene.time_label(1709, 0.5, "s")[-1] == "0.5 s"
    assert scene.time_label(1000, 1000.0, "steps") == ["step 1000", "1000"]
    assert scene.time_label(30, 7.5, "steps")[0] == "step 30  t = 7.5 steps"
    assert scene.time_label(10, 0.5, None)[0] == "step 10  t = 0.5"


def test_frame_renderer_takes_units_and_keeps_walls_in_view(tmp_path):
    walls = np.array([[x, -0.25] for x in np.arange(-0.25, 4.3, 0.1)])
    fr = api.FrameRenderer(tmp_path / "a.png", domain_size=(4.0, 3.0), particle_radius=0.05,
                           color_by="pressure", value_range=(0.0, 2e4), units=WCSPH_UNITS,
                           extent=(-0.25, -0.25, 4.25, 3.0), size=(320, 240))
    fr.add(10, 0.5, np.array([[1.0, 1.0]]), {"pressure": np.array([1e4])},
           groups={"walls": walls})
    fr.close()
    sc = fr._scene
    assert sc.bar.title == "pressure [Pa]" and sc.time_unit == "s"
    px, py = sc.layout.to_pixel(walls)
    assert (px - sc.radius_px).min() >= -1e-6 and (py + sc.radius_px).max() <= 240 + 1e-6
    assert (px + sc.radius_px).max() <= sc.layout.strip_x + 1e-6
    fr = api.FrameRenderer(tmp_path / "b.png", domain_size=(4.0, 3.0), particle_radius=0.05,
                           color_by="pressure", value_range=(0.0, 2e4))
    fr.add(10, 0.5, np.array([[1.0, 1.0]]), {"pressure": np.array([1e4])})
    fr.close()
    assert fr._scene.bar.title == "pressure" and fr._scene.time_unit is None


def make_wcsph_like(path, dx=0.1, domain=(4.0, 3.0), n_frames=3, escaped=True):
    """A dam-break-like SI file: a fluid column, three wall layers outside the box on the
    left, right and bottom (a static group, as wcsph writes it) and, with `escaped`, one
    fluid particle far outside the box on the right (towards the legend)."""
    lx, ly = domain
    layers = (np.arange(3) + 0.5) * dx
    xs = np.arange(-3, int(round(lx / dx)) + 3) * dx + 0.5 * dx
    ys = np.arange(0, int(round(ly / dx))) * dx + 0.5 * dx
    walls = np.concatenate(
        [np.stack([xs, np.full_like(xs, -d)], 1) for d in layers]
        + [np.stack([np.full_like(ys, -d), ys], 1) for d in layers]
        + [np.stack([np.full_like(ys, lx + d), ys], 1) for d in layers])
    gx, gy = np.meshgrid((np.arange(10) + 0.5) * dx, (np.arange(20) + 0.5) * dx)
    fluid = np.stack([gx.ravel(), gy.ravel()], 1)
    if escaped:
        fluid[-1] = (lx + 25 * dx, 0.5 * ly)
    info = RunInfo(model="wcsph", scenario_toml="[simulation]\n", seed=0, threads=1,
                   domain_size=domain, particle_radius=0.5 * dx)
    w = H5MDWriter(path, info, fluid.shape[0], ["velocity", "density", "pressure"],
                   ["kinetic_energy"], compression="none", force=True, units=WCSPH_UNITS,
                   static_groups={"walls": walls})
    rng = np.random.default_rng(0)
    for k in range(n_frames):
        vel = rng.normal(scale=0.3, size=fluid.shape)
        w.write(Frame(step=100 * k, time=0.02 * k, position=fluid,
                      fields={"velocity": vel, "density": 1000 + rng.random(len(fluid)),
                              "pressure": 2e4 * (2.0 - fluid[:, 1]) / 2.0},
                      observables={"kinetic_energy": 500.0 * k * k}))
    w.finish("completed")
    return Path(path), walls


def _trajectory_frame(path, color_by, size=(640, 480)):
    """(scene, image with particles, image without) of the last frame of a file."""
    from sphcli.render.file import _colouring, _read_frame
    from sphcli.render.scene import _Painter, trajectory_scene

    with Trajectory(path) as tr:
        n, groups, per, mode, name = _colouring(tr, color_by)
        data = _read_frame(tr, n - 1, groups, per, name)
        vr = (0.0, 2e4) if mode == "field" else None
        sc = trajectory_scene(tr, size=size, mode=mode, field_name=name, value_range=vr)
        img = sc.frame(int(tr.steps()[-1]), float(tr.times()[-1]),
                       _Painter(mode, name, groups).layers(sc, data))
        empty = sc.frame(int(tr.steps()[-1]), float(tr.times()[-1]), [])
    return sc, img, empty


def test_wcsph_walls_inside_the_frame_and_never_over_the_legend(tmp_path):
    path, walls = make_wcsph_like(tmp_path / "db.h5")
    sc, img, empty = _trajectory_frame(path, "pressure")
    lay = sc.layout
    assert sc.bar.title == "pressure [Pa]" and sc.time_unit == "s"
    # every wall disc lies wholly inside the image and left of the legend strip
    px, py = lay.to_pixel(walls)
    r = sc.radius_px
    eps = 1e-6
    assert (px - r).min() >= -eps and (py + r).max() <= lay.height + eps
    assert (px + r).max() <= lay.strip_x + eps and (py - r).min() >= lay.top - eps
    grey = colormaps.to_uint8(colormaps.OTHER_GROUP_GREY).astype(int)
    is_grey = np.abs(img.astype(int) - grey).max(axis=-1) <= 3
    assert is_grey[int(py.max()) - 1:, :].any()          # the outer bottom layer is drawn
    assert is_grey[:, :int(px.min()) + 2].any()           # and the outer left layer
    # the legend strip and the header band hold no particle pixel: they are the same
    # with and without particles (the escaped particle is cut at the view's edge)
    assert np.array_equal(img[:, lay.strip_x:], empty[:, lay.strip_x:])
    assert np.array_equal(img[:lay.top], empty[:lay.top])
    assert not np.array_equal(img[:, :lay.strip_x], empty[:, :lay.strip_x])
    # and the same through the command line
    out = tmp_path / "db.png"
    r = invoke("render", path, "-o", out, "--frame", "-1", "--color-by", "pressure",
               "--range", "0,20000")
    assert r.exit_code == 0, r.output
    assert np.array_equal(iio.imread(out)[:, lay.strip_x:], empty[:, lay.strip_x:])


def test_colorbar_has_round_ticks_with_labels(tmp_path):
    path, _ = make_wcsph_like(tmp_path / "db.h5", escaped=False)
    sc, img, _ = _trajectory_frame(path, "pressure")
    bar = sc.bar
    assert len(bar.ticks) > 2 and bar.ticks == pytest.approx([0, 5000, 10000, 15000, 20000])
    assert bar.labels == ["0", "5000", "10000", "15000", "20000"]
    # tick marks: the column just right of the bar is dark exactly at one run of rows per
    # tick, at the tick's value (0 at the bottom edge of the bar, 2e4 at 2e4 / 2e4 of it)
    bx1 = sc.layout.strip_x + sc.pad + bar.bar_w
    col = img[:, bx1 + bar.tick_len // 2].astype(int).sum(axis=-1)
    dark = col < 3 * 120
    runs = np.flatnonzero(np.diff(np.r_[0, dark.astype(int), 0]) == 1)
    assert len(runs) == len(bar.ticks) > 2
    by0, by1 = sc._span
    want = [by1 - v / 2e4 * (by1 - by0) for v in bar.ticks]
    got = sorted(np.flatnonzero(dark)[np.abs(np.flatnonzero(dark)[:, None]
                                             - np.array(want)[None]).argmin(0)])
    assert np.allclose(sorted(got), sorted(want), atol=2)
    # a tick label (ink) beside every tick
    lx = bx1 + bar.tick_len + 2
    for y in want:
        patch = img[int(y) - 4:int(y) + 4, lx:lx + bar.label_w].astype(int).sum(axis=-1)
        assert (patch < 3 * 100).sum() >= 4, y
    # fewer ticks in a short bar, still more than two
    small = api.Scene(size=(320, 240), domain_size=(4.0, 3.0), radius=0.05,
                      value_range=(0.0, 2e4), colorbar_title="pressure [Pa]")
    assert 2 < len(small.bar.ticks) <= len(bar.ticks)
    # a tiny image keeps tick marks but has no room for text
    tiny = api.Scene(size=(64, 48), domain_size=(4.0, 3.0), radius=0.05,
                     value_range=(0.0, 2e4), colorbar_title="pressure [Pa]")
    assert tiny.px == 0 and tiny.bar.labels == [] and len(tiny.bar.ticks) >= 2


def test_thesis_like_file_has_screen_units(traj):
    sc, img, empty = _trajectory_frame(traj, "density")
    assert sc.bar.title == "density" and sc.time_unit == "steps"
    # the view holds the box plus a particle radius: no disc is cut at the image edge
    x0, y0, x1, y1 = sc.layout.drawn
    assert x0 > 0 and y0 > sc.layout.top and y1 < sc.layout.height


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


def test_plot_overlays_several_runs_with_units(tmp_path):
    pytest.importorskip("matplotlib")
    from sphcli.render import plot

    a = make_trajectory(tmp_path / "a" / "run.h5")
    b = make_trajectory(tmp_path / "b" / "run.h5", seed=4)
    runs, order = plot.read_runs([a, b])
    assert order == ["kinetic_energy", "mean_density"]
    assert [r.label for r in runs] == ["a/run.h5", "b/run.h5"]       # names made distinct
    fig = plot.observables_figure(runs, order)
    axes = fig.get_axes()
    assert len(axes) == 2
    for ax, name in zip(axes, order):
        lines = ax.get_lines()
        assert len(lines) == 2 and [ln.get_label() for ln in lines] == ["a/run.h5", "b/run.h5"]
        with Trajectory(b) as tr:
            assert np.array_equal(lines[1].get_ydata(), tr.observable(name)[1])
    assert axes[-1].get_xlabel() == "time [steps]"                  # screen units
    assert axes[0].get_ylabel() == "kinetic energy"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["a/run.h5", "b/run.h5"]
    # SI files: the time axis in seconds; two files through the command line
    s1, _ = make_wcsph_like(tmp_path / "s1.h5", n_frames=4)
    s2, _ = make_wcsph_like(tmp_path / "s2.h5", n_frames=3)
    runs, order = plot.read_runs([s1, s2], ["kinetic_energy"])
    fig = plot.observables_figure(runs, order)
    assert fig.get_axes()[0].get_xlabel() == "time [s]"
    assert [len(ln.get_xdata()) for ln in fig.get_axes()[0].get_lines()] == [4, 3]
    out = tmp_path / "both.png"
    r = invoke("plot", s1, s2, "-o", out, "--observable", "kinetic_energy")
    assert r.exit_code == 0, r.output
    assert r.stdout == f"wrote {out}\n" and iio.imread(out).ndim == 3
    # files that measure time differently are not overlaid; a missing observable names
    # its file
    r = invoke("plot", a, s1, "-o", tmp_path / "mixed.png")
    assert r.exit_code == 2
    assert r.stderr == ("error: plot: the files measure time in different units (run.h5: "
                        "steps, s1.h5: s); plot them separately\n")
    r = invoke("plot", s1, a, "-o", tmp_path / "x.png", "--observable", "mean_density")
    assert r.exit_code == 2
    assert r.stderr == (f"error: {s1}: no observable 'mean_density' "
                        "(has: kinetic_energy)\n")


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


def test_the_walls_of_a_moving_tank_are_drawn_where_they_are(tmp_path, monkeypatch):
    """A file of the sloshing scene (sph.wall_motion: A = 2 cm, f = 0.6 Hz; written here,
    not run): a frame's wall particles are drawn at the file's static positions plus that
    frame's tank displacement, the observables tank_offset_x/y the model names for it
    (ExportFacts.wall_offsets); the view holds them over the whole stroke; the last
    frame's picture differs from one drawn with the walls where they start (what render did
    before)."""
    from sphcli.render import sheet
    from sphcli.render.scene import static_extent

    scenario = Path(__file__).resolve().parents[2] / "scenarios" / "validation" / "sloshing.toml"
    times = np.linspace(0.0, 0.5, 11)
    stroke = 0.02 * np.sin(2 * np.pi * 0.6 * times)
    h5 = tmp_path / "slosh.h5"
    info = RunInfo(model="wcsph", scenario_toml=scenario.read_text(), seed=0, threads=1,
                   domain_size=(1.0, 0.6), particle_radius=0.01)
    dx = 0.02
    xs = np.arange(-3, 53) * dx + 0.5 * dx
    ys = np.arange(30) * dx + 0.5 * dx
    at_rest = np.concatenate([np.stack([xs, np.full_like(xs, -0.5 * dx)], 1),
                              np.stack([np.full_like(ys, -0.5 * dx), ys], 1),
                              np.stack([np.full_like(ys, 1.0 + 0.5 * dx), ys], 1)])
    gx, gy = np.meshgrid((np.arange(50) + 0.5) * dx, (np.arange(15) + 0.5) * dx)
    fluid = np.stack([gx.ravel(), gy.ravel()], 1)
    w = H5MDWriter(h5, info, len(fluid), ["velocity"], ["tank_offset_x", "tank_offset_y"],
                   compression="none", force=True, units=WCSPH_UNITS,
                   static_groups={"walls": at_rest})
    for k, t in enumerate(times):
        w.write(Frame(step=10 * k, time=float(t), position=fluid + [stroke[k], 0.0],
                      fields={"velocity": np.zeros_like(fluid)},
                      observables={"tank_offset_x": stroke[k], "tank_offset_y": 0.0}))
    w.finish("completed")
    with Trajectory(h5) as tr:
        offsets = render_file_module.static_offsets(tr)
        np.testing.assert_array_equal(offsets, np.stack([stroke, np.zeros_like(stroke)], 1))
        k = tr.n_frames - 1
        data = {g: p for g, p, _ in render_file_module._read_frame(
            tr, k, tr.groups, {g: tr.fields(g) for g in tr.groups}, None, offsets)}
        np.testing.assert_allclose(data["walls"][:, :2], at_rest + [stroke[k], 0.0])
        np.testing.assert_array_equal(data["fluid"], tr.positions(k, "fluid"))
        assert static_extent(tr, offsets)[2] == pytest.approx(at_rest[:, 0].max() + stroke.max())
        assert static_extent(tr)[2] == pytest.approx(at_rest[:, 0].max())
    moved = sheet.render_last_frame_array(h5)
    monkeypatch.setattr(sheet, "static_offsets", lambda traj: None)
    still = sheet.render_last_frame_array(h5)
    assert moved.shape == still.shape and np.any(moved != still)
