"""The rig part of the public API: every public name is documented, the package ships its
type information (py.typed, _core.pyi), and the stub names only what the compiled module has."""

import ast
import inspect
from pathlib import Path

import pytest

import blendcore as bc
from blendcore import _atomic, character, cli, mesh_info, methods, preview, rig
from blendcore.formats import (character_io, gltf, gltf_character, obj_folder, obj_groups, rig_io, usd,
                               usd_character)

MODULES = [rig, rig_io, obj_folder, gltf, usd, cli, methods, mesh_info, preview, _atomic, character, character_io,
           obj_groups, gltf_character, usd_character]
PACKAGE = Path(bc.__file__).resolve().parent


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_every_public_name_has_a_docstring(module):
    assert module.__doc__ and module.__doc__.strip()
    for name, value in vars(module).items():
        if name.startswith("_") or getattr(value, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(value) or inspect.isclass(value):
            assert value.__doc__ and value.__doc__.strip(), f"{module.__name__}.{name} has no docstring"
        if inspect.isclass(value):
            for attr, member in vars(value).items():
                if not attr.startswith("_") and (inspect.isfunction(member) or isinstance(member, property)):
                    doc = member.__doc__ if not isinstance(member, property) else member.fget.__doc__
                    assert doc and doc.strip(), f"{module.__name__}.{name}.{attr} has no docstring"


def test_rig_names_are_exported():
    for name in ["BlendshapeSet", "RigFileError", "read_blendshapes", "write_blendshapes", "Character", "Part",
                 "PART_KINDS", "read_character", "write_character"]:
        assert name in bc.__all__ and hasattr(bc, name)


def test_type_information_is_shipped():
    assert (PACKAGE / "py.typed").is_file()
    assert (PACKAGE / "_core.pyi").is_file()


def test_stub_names_exist_in_the_compiled_module():
    from blendcore import _core

    tree = ast.parse((PACKAGE / "_core.pyi").read_text())
    names = [node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))]
    assert "StructureAwareTransfer" in names and "read_mesh" in names
    for name in names:
        assert hasattr(_core, name), f"_core.pyi declares {name}, which blendcore._core does not have"


def _stub_members():
    """{class or function name: set of public member names} as _core.pyi declares them."""
    tree = ast.parse((PACKAGE / "_core.pyi").read_text())
    members = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            members[node.name] = set()
        elif isinstance(node, ast.ClassDef):
            members[node.name] = {item.name for item in node.body
                                  if isinstance(item, ast.FunctionDef) and not item.name.startswith("_")}
    return members


def test_every_compiled_name_and_member_has_a_stub():
    # The other direction: a name added to blendcore._core without a stub fails here, so the
    # type information cannot silently fall behind the module.
    from blendcore import _core

    stubs = _stub_members()
    for name, value in vars(_core).items():
        if name.startswith("_") or not (inspect.isclass(value) or inspect.isbuiltin(value)):
            continue
        assert name in stubs, f"blendcore._core.{name} has no stub in _core.pyi"
        if inspect.isclass(value):
            public = {attr for attr in vars(value) if not attr.startswith("_")}
            missing = public - stubs[name]
            assert not missing, f"_core.pyi lacks {name}.{', '.join(sorted(missing))}"


def test_every_compiled_name_is_exported_and_documented():
    from blendcore import _core

    for name, value in vars(_core).items():
        if name.startswith("_") or not (inspect.isclass(value) or inspect.isbuiltin(value)):
            continue
        exported = getattr(bc, name, None)
        # the compiled object itself, or a documented Python subclass of it (Correspondence adds
        # the fit's report and .npz files over the C++ class)
        same = exported is value or (inspect.isclass(value) and inspect.isclass(exported)
                                     and issubclass(exported, value))
        assert name in bc.__all__ and same, f"blendcore does not export {name}"
        assert value.__doc__ and value.__doc__.strip(), f"blendcore.{name} has no docstring"
        assert exported.__doc__ and exported.__doc__.strip(), f"blendcore.{name} has no docstring"
