"""Interrupting `blendcore transfer` (SIGINT) at any moment leaves either the complete output
or nothing: no partial file, no temporary file, no half-written folder."""

import signal
import subprocess
import sys

import pytest

import blendcore as bc
from conftest import SAMPLE


def _sigint_default():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


# Seconds before the signal; the last is long enough for the run to finish first.
DELAYS = [0.05, 0.2, 0.4, 0.6, 0.9, 1.3, 60.0]


@pytest.mark.parametrize("output_name", ["rig.glb", "rig_folder"])
def test_sigint_leaves_complete_output_or_nothing(tmp_path, output_name):
    outcomes = set()
    for k, delay in enumerate(DELAYS):
        folder = tmp_path / f"run{k}"
        folder.mkdir()
        target = folder / output_name
        process = subprocess.Popen(
            [sys.executable, "-m", "blendcore.cli", "transfer", str(SAMPLE / "reference"),
             str(SAMPLE / "source_face.obj"), "-o", str(target)],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            # a runner that starts the tests in the background (`cmd &` in a script) hands them
            # SIGINT ignored, and Python then installs no handler: give the CLI the default back
            preexec_fn=_sigint_default)
        try:
            process.wait(timeout=delay)  # finished before the signal was due: none is sent
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
        leftovers = [p.name for p in folder.iterdir() if p.name != output_name]
        assert not leftovers, f"delay {delay}: temporary files left behind: {leftovers}"
        if target.exists():
            # Finished, or interrupted after the atomic rename (e.g. while printing the
            # summary): either way the output must be complete and readable.
            rig = bc.read_blendshapes(target)
            assert len(rig.names) == 5
            outcomes.add("complete")
        else:
            # Interrupted before the output appeared: the run must say it failed (130 from the
            # CLI's handler, or whatever the interpreter makes of a signal during its imports).
            assert process.returncode != 0, stderr.decode()
            outcomes.add("interrupted")
    assert "interrupted" in outcomes  # the early signals really interrupted something
    assert "complete" in outcomes  # the late ones let it finish
