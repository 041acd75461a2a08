"""What the add-on's operators share: how an error becomes a Blender report, and the named
landmarks a user marks on a mesh object (vertex groups, or vertices selected one by one).

Errors: :func:`run_reported` runs an operator's work and turns every exception into one
``self.report({'ERROR'}, …)`` line and ``{'CANCELLED'}`` (a :class:`Refusal` as it is; the library's
``ValueError``/``RuntimeError``/``KeyError`` prefixed ``blendcore:``), never a traceback, and
always ends the progress cursor and the status-bar text.
"""

from __future__ import annotations

from typing import Callable, Dict, Set

import numpy as np

from ..named_landmarks import LANDMARK_NAMES
from . import mesh_data
from .key_transfer import landmarks_from_groups, landmarks_from_selection


class Refusal(Exception):
    """A reason not to run, reported to the user as one line."""


def one_line(err: BaseException) -> str:
    """An exception's message on one line (its type's name when it has none)."""
    return " ".join(str(err).split()) or type(err).__name__


def run_reported(operator, context, work: Callable[[], Set[str]]) -> Set[str]:
    """``work()``'s result, or ``{'CANCELLED'}`` with its exception reported as an error (see the
    module docstring). The window manager's progress and the workspace's status text are ended
    either way."""
    wm = context.window_manager
    try:
        return work()
    except Refusal as why:
        operator.report({"ERROR"}, str(why))
    except KeyError as err:
        operator.report({"ERROR"}, f"blendcore: {err.args[0] if err.args else err}")
    except (ValueError, RuntimeError, MemoryError) as err:
        operator.report({"ERROR"}, f"blendcore: {one_line(err)}")
    except Exception as err:  # anything else still becomes a report, never a traceback
        operator.report({"ERROR"}, f"blendcore: unexpected {type(err).__name__}: {err}")
    finally:
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
    return {"CANCELLED"}


def named_landmarks_of(obj, positions: np.ndarray, label: str) -> Dict[str, int]:
    """``{landmark name: vertex index}`` marked on the mesh object ``obj`` (its vertices at
    ``positions`` (n, 3)): its vertex groups named like :data:`~blendcore.named_landmarks.LANDMARK_NAMES`
    (any of them; a group of several vertices gives the one nearest their centre), or, when it has
    none of those groups, its vertices selected one by one in Edit Mode (the select history), all
    eight in that order. ``label`` names the object in messages (``"the target 'head'"``).
    Refusal when it has neither; ValueError for an empty group or a bad selection."""
    groups = mesh_data.vertex_groups_named(obj, LANDMARK_NAMES)
    if groups:
        return landmarks_from_groups(groups, positions, label)
    history = mesh_data.selection_history(obj)
    if not history:
        raise Refusal(f"named landmarks: {label} has no vertex group named {', '.join(LANDMARK_NAMES)} and no "
                      "vertices selected one by one in Edit Mode (select its 8 landmark vertices in that order, or "
                      "make the groups)")
    return landmarks_from_selection(history, label)
