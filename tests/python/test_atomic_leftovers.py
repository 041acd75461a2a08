"""Temporaries that a killed writer leaves behind (blendcore._atomic.remove_temporaries): the batch
removes them once every worker is done, and only those of its own outputs."""

import os

from blendcore._atomic import atomic_folder, atomic_path, remove_temporaries, temporary_target


#: the writes left open (their context managers would clean up if collected)
_HELD = []


def left_behind(context):
    """Enters a write and never leaves it, as a process killed in the middle of it does."""
    _HELD.append(context)
    return context.__enter__()


def test_the_temporaries_of_a_killed_write_are_named_after_their_target(tmp_path):
    rig = left_behind(atomic_path(tmp_path / "id1.glb"))
    corr = left_behind(atomic_path(tmp_path / "id1.correspondence.npz"))
    folder = left_behind(atomic_folder(tmp_path / "id1_obj"))
    bare = left_behind(atomic_path(tmp_path / "README"))
    assert temporary_target(rig.name) == "id1.glb"
    assert temporary_target(corr.name) == "id1.correspondence.npz"
    assert temporary_target(folder.name) == "id1_obj"
    assert temporary_target(bare.name) == "README"
    for name in ("id1.glb", ".id1.glb", ".id1.tmp.glb", ".id1.abc.tmp.glb", "batch_report.csv"):
        assert temporary_target(name) is None, name


def test_only_the_given_targets_temporaries_are_removed(tmp_path):
    mine = [left_behind(atomic_path(tmp_path / "id1.glb")), left_behind(atomic_path(tmp_path / "id1.glb")),
            left_behind(atomic_folder(tmp_path / "id1_obj"))]
    (mine[2] / "neutral.obj").write_text("v 0 0 0\n")   # a folder half written
    others = [left_behind(atomic_path(tmp_path / "id1.x.glb")),   # another head whose id starts the same
              left_behind(atomic_path(tmp_path / "id2.glb"))]
    (tmp_path / "id1.glb").write_bytes(b"done")          # the finished output itself stays
    (tmp_path / ".hidden").write_text("a user's file")
    assert remove_temporaries(tmp_path, {"id1.glb", "id1_obj"}) == 3
    assert not any(p.exists() for p in mine)
    assert all(p.exists() for p in others)
    assert (tmp_path / "id1.glb").read_bytes() == b"done" and (tmp_path / ".hidden").exists()
    assert remove_temporaries(tmp_path, {"id1.glb"}) == 0
    assert sorted(os.listdir(tmp_path)) == sorted([".hidden", "id1.glb"] + [p.name for p in others])
