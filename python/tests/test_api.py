"""The public API: every name documented, typed in the stub, and the package typed."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import quadctl

PKG = Path(quadctl.__file__).parent


def test_every_public_name_has_a_docstring():
    assert quadctl.__all__  # non-empty
    for name in quadctl.__all__:
        obj = getattr(quadctl, name)
        if callable(obj) or inspect.isclass(obj):
            assert inspect.getdoc(obj), name
    for cls in (quadctl.Scenario, quadctl.Flight, quadctl.Gains):
        # Methods and properties carry docstrings; plain attributes are in the class docstring.
        members = [
            m for m in dir(cls)
            if not m.startswith("_") and (callable(getattr(cls, m)) or isinstance(getattr(cls, m), property)
                                          or type(getattr(cls, m)).__name__ == "getset_descriptor")
        ]
        assert members or cls is quadctl.Gains
        doc = inspect.getdoc(cls) or ""
        for m in dir(cls):
            if not m.startswith("_") and m not in members:
                assert m in doc, f"{cls.__name__}.{m} is not described in the class docstring"
        for m in members:
            assert inspect.getdoc(getattr(cls, m)), f"{cls.__name__}.{m}"


def test_stub_covers_the_public_api():
    stub = ast.parse((PKG / "__init__.pyi").read_text())
    names = set()
    for node in stub.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    missing = set(quadctl.__all__) - names
    assert not missing, missing
    assert (PKG / "py.typed").is_file()


def test_version_and_columns():
    assert quadctl.__version__.count(".") == 2
    # The base columns of trajectory.csv (a flight adds measured/rotor columns when present).
    assert quadctl.COLUMNS[0] == "t" and len(quadctl.COLUMNS) == 34
    assert quadctl.COLUMNS[-6:] == ("xd_ref", "yd_ref", "zd_ref", "psid_ref", "thetad_ref", "phid_ref")
    assert isinstance(quadctl.HAS_STUDY, bool)
