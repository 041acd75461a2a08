"""The sample motion in data/sample/motion is what data/sample/make_sample_motion.py writes,
byte for byte, and its readers see what the script meant: 240 frames at 60 fps, the curves."""

import sys

import numpy as np

import blendcore as bc
from conftest import SAMPLE

sys.path.insert(0, str(SAMPLE))
import make_sample_motion  # noqa: E402

FILES = ["live_link_face.csv", "weights.csv", "marker_vertices.txt", "markers_vicon.csv"]


def test_the_committed_motion_is_what_the_script_writes(tmp_path):
    (tmp_path / "reference").symlink_to(SAMPLE / "reference")
    make_sample_motion.main(here=tmp_path)
    for name in FILES:
        assert (tmp_path / "motion" / name).read_bytes() == (SAMPLE / "motion" / name).read_bytes(), name


def test_the_readers_see_the_curves():
    curves = make_sample_motion.curves()
    live = bc.read_weight_curves(SAMPLE / "motion" / "live_link_face.csv")
    assert live.source_format == "live-link-face" and live.fps == 60 and live.frame_count == 240
    np.testing.assert_allclose(live.weights[:, live.names.index("EyeBlinkLeft")], curves["EyeBlinkLeft"], atol=1e-6)
    take = bc.read_markers(SAMPLE / "motion" / "markers_vicon.csv")
    assert take.fps == 60 and take.positions.shape == (240, 40, 3) and take.meters_per_unit == 0.001
    assert np.isnan(take.positions[100:110, 7]).all() and np.isfinite(np.delete(take.positions, 7, axis=1)).all()
