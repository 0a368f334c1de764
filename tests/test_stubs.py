"""The hand-written stub python/cvq/_core.pyi against the compiled module, as in pydantic-core.

* ``mypy.stubtest cvq._core`` imports the built extension and checks that every class,
  method, property and signature in the stub matches the runtime one (and that nothing
  public is missing). No allowlist is needed; if one ever is, put it in
  tests/stubtest_allowlist.txt with a comment on every entry, and it is passed along.
* ``mypy --strict`` on the stub itself and on tests/typed_example.py, which uses the public
  API the way a user would and pins the promised types with ``assert_type``.

Both run in subprocesses started together, so the module costs one stubtest run (~7 s).
The stub checks the installed build: after changing src/bindings.rs, rebuild
(``pip install -e .``) before running this.
"""
from __future__ import annotations

import runpy
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mypy")

ROOT = Path(__file__).resolve().parent.parent
STUB = ROOT / "python" / "cvq" / "_core.pyi"
EXAMPLE = ROOT / "tests" / "typed_example.py"
ALLOWLIST = ROOT / "tests" / "stubtest_allowlist.txt"


@pytest.fixture(scope="module")
def checks(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    """Starts stubtest and mypy in parallel; each test waits for its own."""
    stubtest = [sys.executable, "-m", "mypy.stubtest", "cvq._core"]
    if ALLOWLIST.exists():
        stubtest += ["--allowlist", str(ALLOWLIST)]
    cache_plugin = getattr(request.config, "cache", None)  # absent under -p no:cacheprovider
    cache = cache_plugin.mkdir("mypy") if cache_plugin else tmp_path_factory.mktemp("mypy")
    mypy = [
        sys.executable, "-m", "mypy", "--strict", "--no-color-output",
        # Report errors in the two files named here only, not in the rest of cvq.
        "--follow-imports=silent", "--cache-dir", str(cache),
        str(STUB), str(EXAMPLE),
    ]
    procs = {
        # stubtest writes a .mypy_cache into its working directory: keep it out of the repo.
        "stubtest": subprocess.Popen(stubtest, cwd=tmp_path_factory.mktemp("stubtest"),
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True),
        "mypy": subprocess.Popen(mypy, cwd=ROOT,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True),
    }
    yield procs
    for p in procs.values():
        if p.poll() is None:
            p.kill()
            p.wait()


def finish(proc: subprocess.Popen[str]) -> tuple[int, str]:
    out, _ = proc.communicate(timeout=300)
    return proc.returncode, out


@pytest.mark.slow  # mypy's stubtest imports and inspects the whole built module
@pytest.mark.xdist_group("stubs")  # one worker starts the two checks
def test_stubtest_matches_the_built_module(checks) -> None:
    rc, out = finish(checks["stubtest"])
    assert rc == 0, f"stubtest found differences between _core.pyi and the build:\n{out}"


@pytest.mark.xdist_group("stubs")  # one worker starts the two checks
def test_stub_and_typed_example_pass_mypy_strict(checks) -> None:
    rc, out = finish(checks["mypy"])
    assert rc == 0, f"mypy --strict:\n{out}"


def test_typed_example_runs() -> None:
    """The typed example is also a working program, so its types describe real behaviour."""
    with pytest.raises(SystemExit) as ended:
        runpy.run_path(str(EXAMPLE), run_name="__main__")
    assert ended.value.code == 0


def _stub_docstrings() -> dict[str, str]:
    """Qualified name -> docstring of every class, method and property in the stub."""
    import ast
    import inspect

    tree = ast.parse(STUB.read_text())
    docs: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and (d := ast.get_docstring(node)) is not None:
            docs[node.name] = inspect.cleandoc(d)
        if isinstance(node, ast.ClassDef):
            if (d := ast.get_docstring(node)) is not None:
                docs[node.name] = inspect.cleandoc(d)
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and (d := ast.get_docstring(item)) is not None:
                    docs.setdefault(f"{node.name}.{item.name}", inspect.cleandoc(d))
    return docs


def test_runtime_docstrings_are_the_stub_docstrings() -> None:
    """The docstrings are written once, in _core.pyi; build.rs compiles them into the module,
    so help() in a notebook shows what an editor shows."""
    import cvq._core as core

    docs = _stub_docstrings()
    assert len(docs) > 40
    differ = []
    for name, doc in docs.items():
        if name.endswith("__") and not name.endswith(("__getstate__",)):
            continue  # slot methods (__len__, __eq__) carry CPython's generic wrapper docs
        obj = core
        for part in name.split("."):
            obj = getattr(obj, part)
        if (obj.__doc__ or "").strip() != doc.strip():
            differ.append(name)
    assert not differ, differ
    assert core.__doc__ is not None and core.__doc__.startswith("Typed interface of")
