"""ShapeAnimation (blendcore.animation.shape_animation): validation naming the argument, the
time base (frames, seconds, duration), selecting shapes and ordering them as a rig's targets."""

import numpy as np
import pytest

import blendcore as bc
from blendcore.animation import ShapeAnimation


def test_time_base():
    animation = ShapeAnimation(np.linspace(0, 1, 20).reshape(10, 2), ["jawOpen", "eyeBlink_L"], 25, start_frame=50)
    assert animation.frame_count == 10 and animation.shape_count == 2 and len(animation) == 10
    np.testing.assert_array_equal(animation.frames, np.arange(50, 60))
    np.testing.assert_allclose(animation.times, np.arange(50, 60) / 25)
    assert animation.end_frame == 59 and animation.duration == pytest.approx(9 / 25)
    assert ShapeAnimation([[0.5]], ["a"], 30).duration == 0
    assert animation.names == ("jawOpen", "eyeBlink_L") and animation.fps == 25.0
    np.testing.assert_array_equal(animation.curve("eyeBlink_L"), animation.weights[:, 1])


def test_weights_are_a_read_only_copy():
    source = np.zeros((3, 1))
    animation = ShapeAnimation(source, ["a"], 30)
    source[0, 0] = 1
    assert animation.weights[0, 0] == 0
    with pytest.raises(ValueError):
        animation.weights[0, 0] = 1
    with pytest.raises(AttributeError):
        animation.fps = 60  # frozen


@pytest.mark.parametrize("kwargs, message", [
    ({"weights": np.zeros((0, 2))}, r"weights must have shape \(T, k\) with T >= 1"),
    ({"weights": np.zeros(4)}, r"weights must have shape \(T, k\)"),
    ({"weights": [[0.1, np.nan]]}, r"weights must be finite, got nan at frame row 0, shape column 1"),
    ({"names": ["a"]}, r"names has 1 entries for 2 weight columns"),
    ({"names": ["a", "a"]}, r"names must be unique, repeated: a"),
    ({"names": "ab"}, r"names must be a sequence"),
    ({"fps": 0}, r"fps must be a finite number > 0, got 0"),
    ({"fps": -24}, r"fps must be a finite number > 0"),
    ({"fps": float("inf")}, r"fps must be a finite number > 0"),
    ({"fps": "fast"}, r"fps must be a number > 0"),
    ({"start_frame": 1.5}, r"start_frame must be an integer"),
])
def test_validation_names_the_argument(kwargs, message):
    args = {"weights": [[0.1, 0.2]], "names": ["a", "b"], "fps": 30, **kwargs}
    with pytest.raises(ValueError, match=message):
        ShapeAnimation(**args)


def test_select_and_rig_order():
    animation = ShapeAnimation([[0.1, 0.2, 0.3]], ["jawOpen", "eyeBlink_L", "mouthClose"], 30)
    assert animation.select(["mouthClose", "jawOpen"]).weights.tolist() == [[0.3, 0.1]]
    with pytest.raises(KeyError, match="no animated shape called smile"):
        animation.select(["smile"])
    rig_names = ["eyeBlink_R", "mouthClose", "jawOpen", "eyeBlink_L"]
    np.testing.assert_array_equal(animation.weights_for(rig_names), [[0.0, 0.3, 0.1, 0.2]])
    assert animation.for_rig(rig_names).names == tuple(rig_names)
    with pytest.raises(ValueError, match="the rig has no shape called mouthClose"):
        animation.weights_for(["jawOpen", "eyeBlink_L"])


def test_exported_from_the_package_root():
    assert bc.ShapeAnimation is ShapeAnimation
