"""Animation previews (blendcore.preview.write_animation_preview): the contact sheet PNG and the
GIF of the sample ICT rig animated, read back with Pillow (size, frame count, frame duration),
the frames shown, pixels that change where the face moves, the linear blend they draw, and the
errors (MP4 without ffmpeg, unknown extensions, frames outside the take)."""

import numpy as np
import pytest
from PIL import Image

import blendcore as bc
from blendcore.animation import ShapeAnimation
from blendcore.preview import animation_frame_positions
from conftest import SAMPLE


@pytest.fixture(scope="module")
def rig():
    return bc.read_blendshapes(SAMPLE / "reference")


@pytest.fixture(scope="module")
def animation():
    jaw = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(30) / 29)  # closed, open at frame 14/15, closed
    return ShapeAnimation(jaw[:, None], ["jawOpen"], 24, start_frame=100)


def test_frame_positions_are_the_linear_blend(rig, animation):
    positions = animation_frame_positions(rig, animation, [0, 14])
    np.testing.assert_allclose(positions[0], rig.neutral, atol=1e-12)
    w = animation.weights[14, 0]
    np.testing.assert_allclose(positions[1], rig.neutral + w * (rig["jawOpen"] - rig.neutral), atol=1e-12)


def test_contact_sheet(tmp_path, rig, animation):
    path = tmp_path / "sheet.png"
    shown = bc.write_animation_preview(rig, animation, path)
    assert shown[0] == 100 and shown[-1] == 129 and len(shown) == 12  # evenly spaced, first to last
    assert shown == sorted(shown)
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size[0] > image.size[1] > 100  # 6 columns, 2 rows
    picked = bc.write_animation_preview(rig, animation, tmp_path / "two.png", frames=[100, 114])
    assert picked == [100, 114]
    with Image.open(tmp_path / "two.png") as image:
        pixels = np.asarray(image.convert("L"), dtype=np.float64)
    left, right = pixels[:, : pixels.shape[1] // 2], pixels[:, pixels.shape[1] // 2:]
    assert left.shape == right.shape or abs(left.shape[1] - right.shape[1]) <= 1
    width = min(left.shape[1], right.shape[1])
    # the open jaw changes the picture; the closed one is the neutral
    assert np.abs(left[:, :width] - right[:, :width]).mean() > 1.0


def test_gif(tmp_path, rig, animation):
    path = tmp_path / "take.gif"
    shown = bc.write_animation_preview(rig, animation, path, frames=range(100, 110))
    assert shown == list(range(100, 110))
    with Image.open(path) as image:
        assert image.format == "GIF" and image.n_frames == 10
        durations = []
        frames = []
        for i in range(image.n_frames):
            image.seek(i)
            durations.append(image.info["duration"])
            frames.append(np.asarray(image.convert("L"), dtype=np.float64))
    # the take's rate (GIF stores hundredths of a second: 1/24 s is written as 40 ms)
    assert all(abs(d - 1000 / 24) <= 10 for d in durations)
    assert np.abs(frames[0] - frames[9]).mean() > 0.5  # the jaw opens over the first ten frames


def test_mp4_without_ffmpeg_names_the_alternatives(tmp_path, rig, animation, monkeypatch):
    from matplotlib import animation as mpl_animation

    monkeypatch.setattr(mpl_animation.writers, "is_available", lambda name: False)
    path = tmp_path / "take.mp4"
    with pytest.raises(ValueError, match=r"needs ffmpeg, which is not installed; write \.gif .* or a \.png contact"):
        bc.write_animation_preview(rig, animation, path)
    assert not path.exists()


def test_errors(tmp_path, rig, animation):
    with pytest.raises(ValueError, match="unknown extension .avi"):
        bc.write_animation_preview(rig, animation, tmp_path / "take.avi")
    with pytest.raises(ValueError, match=r"frames must be frame numbers of the animation \(100 to 129\), got \[5\]"):
        bc.write_animation_preview(rig, animation, tmp_path / "x.png", frames=[5])
    stranger = ShapeAnimation([[1.0]], ["tongueOut"], 30)
    with pytest.raises(ValueError, match="the rig has no shape called tongueOut"):
        bc.write_animation_preview(rig, stranger, tmp_path / "x.png")
    assert list(tmp_path.iterdir()) == []
