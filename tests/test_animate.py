"""Animation: geometry of the drawn system, a GIF that reads back, coning tilt in pixels."""

import math
import os

import numpy as np
import pytest
from PIL import Image

import parajax as pj
from parajax._animate import frame_geometry
from parajax._cli import main

T1 = 200.0
# Same t1, save grid and batch shape as the `parajax animate --t1 200` run in
# test_cli_animate, so all three solves share one compilation.
TS = np.linspace(0.0, T1, 2001)
EXAMPLES = os.path.join(os.path.dirname(__file__), os.pardir, "parajax", "examples")


@pytest.fixture(scope="module")
def trajs():
    """The basic system gliding undisturbed, and after a 40 deg lateral
    displacement, which settles into coning."""
    s = pj.presets.white_wolf()
    glide = pj.simulate(s, pj.glide_state(s), T1, ts=TS)
    cone = pj.simulate(s, pj.disturb(s, 0.0, math.radians(40)), T1, ts=TS)
    for traj in (glide, cone):
        assert int(traj.result) == int(pj.Result.success)
    return glide, cone


def _masks(png):
    img = np.asarray(Image.open(png).convert("RGB")).astype(float) / 255.0
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    canopy = (r > 0.3) & (r > 2.2 * g) & (r > 2.2 * b)
    payload = (b > 0.4) & (b > 2.0 * r) & (b > 1.5 * g)
    return img, canopy, payload


def _centre(mask):
    rows, cols = np.nonzero(mask)
    return np.array([cols.mean(), rows.mean()])


def test_frame_geometry_glide_is_vertical(trajs):
    glide, _ = trajs
    r_c = float(glide.system.r_c)
    g = frame_geometry(np.asarray(glide.state)[0], r_c)
    assert g["tilt_deg"] == pytest.approx(0.0, abs=1e-6)
    d = g["canopy"] - g["payload"]
    np.testing.assert_allclose(d, [0.0, 0.0, 1.0], atol=1e-12)  # canopy L above payload
    # the centroid divides L as 1/(1+r_c) : r_c/(1+r_c)
    assert np.linalg.norm(g["canopy"] - g["centroid"]) == pytest.approx(1 / (1 + r_c))
    assert np.linalg.norm(g["payload"] - g["centroid"]) == pytest.approx(r_c / (1 + r_c))
    # skirt points lie on a circle of the drawn radius around the axis
    rim = g["skirt"] - g["canopy"]
    radial = rim - np.outer(rim @ g["axis"], g["axis"])
    np.testing.assert_allclose(np.linalg.norm(radial, axis=1), 0.25, rtol=1e-12)


def test_frame_geometry_tilt_is_coning_angle(trajs):
    _, cone = trajs
    beta = np.degrees(np.asarray(cone.coning_angle))
    state = np.asarray(cone.state)
    for j in (0, 400, 900):
        g = frame_geometry(state[j], float(cone.system.r_c))
        assert g["tilt_deg"] == pytest.approx(beta[j], abs=1e-8)
        d = g["canopy"] - g["payload"]
        assert np.hypot(d[0], d[1]) == pytest.approx(math.sin(math.radians(beta[j])), rel=1e-9)


def _side_view_azim(traj, j):
    """Camera azimuth that puts the canopy's horizontal offset across the image."""
    g = frame_geometry(np.asarray(traj.state)[j], float(traj.system.r_c))
    d = g["canopy"] - g["payload"]
    return math.degrees(math.atan2(d[1], d[0])) + 90.0


def test_render_frame_canopy_displaced_during_coning(trajs, tmp_path):
    glide, cone = trajs
    j = int(np.searchsorted(TS, 160.0))  # well into the coning motion
    beta = math.degrees(float(np.asarray(cone.coning_angle)[j]))
    assert beta > 30.0
    ratios = {}
    for name, traj, azim in (("glide", glide, -60.0), ("cone", cone, _side_view_azim(cone, j))):
        png = tmp_path / f"{name}.png"
        g = pj.render_frame(traj, j, png, view=(0.0, azim), dpi=80)
        img, canopy, payload = _masks(png)
        assert canopy.sum() > 200 and payload.sum() > 20, name
        c, p = _centre(canopy), _centre(payload)
        # the coloured blobs sit where the geometry projects
        assert np.linalg.norm(c - g["canopy_px"]) < 15, name
        assert np.linalg.norm(p - g["payload_px"]) < 6, name
        assert c[1] < p[1]  # canopy above the payload in the picture
        ratios[name] = abs(c[0] - p[0]) / abs(c[1] - p[1])
    # Side view: horizontal/vertical pixel offset ~ tan(beta) (perspective and
    # the dome's shading shift it a little); undisturbed glide hangs vertical.
    assert ratios["glide"] < 0.05
    assert ratios["cone"] == pytest.approx(math.tan(math.radians(beta)), rel=0.1)


def test_animate_gif_reads_back(trajs, tmp_path):
    _, cone = trajs
    path = tmp_path / "coning.gif"
    seen = []
    out = pj.animate(
        cone,
        path,
        frames=6,
        t_start=150.0,
        t_stop=180.0,
        dpi=50,
        progress=lambda i, n: seen.append((i, n)),
    )
    assert out == str(path) and os.path.getsize(path) > 10_000
    assert seen[-1] == (6, 6)
    with Image.open(path) as im:
        assert im.n_frames == 6
        assert im.size == (250, 250)
        firsts = []
        for k in (0, 3, 5):
            im.seek(k)
            rgb = im.convert("RGB")
            rgb.save(tmp_path / f"f{k}.png")
            img, canopy, payload = _masks(tmp_path / f"f{k}.png")
            nonwhite = (img.sum(axis=2) < 2.9).mean()
            assert nonwhite > 0.05  # not blank
            assert canopy.sum() > 50 and payload.sum() > 5
            firsts.append(_centre(canopy))
    # the canopy moves round its cone between frames
    assert np.linalg.norm(firsts[0] - firsts[1]) > 5


def test_animate_errors(trajs, tmp_path):
    glide, cone = trajs
    s = pj.presets.white_wolf()
    batch = pj.Trajectory(
        cone.ts, np.stack([cone.state] * 2), np.zeros(2, int), np.full(2, T1), np.zeros(2, int), s
    )
    with pytest.raises(ValueError, match="one trajectory"):
        pj.animate(batch, tmp_path / "x.gif")
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        pj.animate(cone, tmp_path / "x.avi")
    with pytest.raises(ValueError, match="animation window"):
        pj.animate(cone, tmp_path / "x.gif", t_start=150.0, t_stop=250.0)
    with pytest.raises(ValueError, match="index must be in"):
        pj.render_frame(cone, 5000)
    import shutil

    if shutil.which("ffmpeg") is None:
        with pytest.raises(ValueError, match="needs ffmpeg"):
            pj.animate(cone, tmp_path / "x.mp4")


def test_cli_animate(tmp_path, capsys):
    out = tmp_path / "m.gif"
    cfg = os.path.join(EXAMPLES, "white_wolf_basic.toml")  # --config end to end
    argv = [
        "animate",
        "--config",
        cfg,
        "--lateral",
        "40",
        "--t1",
        "200",
        "--start",
        "150",
        "--frames",
        "4",
        "--dpi",
        "40",
        "--out",
        str(out),
        "--json",
    ]
    assert main(argv) == 0
    with Image.open(out) as im:
        assert im.n_frames == 4
    printed = capsys.readouterr().out
    assert '"frames": 4' in printed and '"motion": "coning"' in printed
    assert main(["animate", "--out", str(tmp_path / "m.png")]) == 2
    assert ".gif or .mp4" in capsys.readouterr().err
    assert main(["animate", "--t1", "10", "--start", "10", "--out", str(out)]) == 2
    assert "--start must be in" in capsys.readouterr().err
