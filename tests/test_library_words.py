"""The libraries know no command line: no string in sim, telemetry, replay or sweep names a
`--flag` of burnout; their hints name arguments ("`how=event`", sim.errors.argument) and
the command line writes them as its flags, so what a user of the CLI reads is unchanged."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from burnout.cli import main
from sim.errors import InputError, argument, with_flags

ROOT = Path(__file__).resolve().parents[1]
LIBRARIES = ("sim", "telemetry", "replay", "sweep")
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
# Flags of other programs, which the library starts or tells the user to start.
OTHER_PROGRAMS = {
    "telemetry/run_status.py": {"--streamrate", "--master"},  # mavproxy.py, in the start line
    "replay/overlay.py": {"--serve-web", "--bind", "--web-viewer-port", "--port"},  # rerun
}


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            first = node.body[0] if node.body else None
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                out.add(id(first.value))
    return out


def test_no_library_string_names_a_flag():
    found = []
    for pkg in LIBRARIES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            tree = ast.parse(path.read_text(encoding="utf-8"), rel)
            docs = _docstrings(tree)
            allowed = OTHER_PROGRAMS.get(rel, set())
            for node in ast.walk(tree):
                if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                        and id(node) not in docs):
                    flags = set(FLAG.findall(node.value)) - allowed
                    found += [f"{rel}:{node.lineno}: {f}" for f in sorted(flags)]
    assert not found, "library strings naming CLI flags:\n" + "\n".join(found)


def test_the_scan_sees_a_flag_in_an_fstring_part():
    """The check can fail: a flag inside an f-string's literal part is a Constant too."""
    tree = ast.parse('raise InputError(f"{path}: try --align auto")')
    texts = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)]
    assert any(FLAG.search(t) for t in texts)


def test_argument_references_become_flags_only_where_listed():
    flags = {"how": "--align", "imu": "--imu", "vary": "--vary"}
    assert argument("how", "event") == "`how=event`" and argument("imu") == "`imu`"
    assert (with_flags("use `how=auto` or an offset; pick one with `imu`; `other=1`", flags)
            == "use --align auto or an offset; pick one with --imu; `other=1`")
    err = InputError("bad draw (see `imu`)", origin="`vary` (run 3)", field="yaw_rad")
    assert str(err.renamed(flags)) == "--vary (run 3): field 'yaw_rad': bad draw (see --imu)"
    assert err.renamed({}) is err
    plain = InputError("expected 1", origin="how")
    assert str(plain.renamed(flags)) == "--align: expected 1"


def _gyro_csv(path: Path) -> Path:
    rows = "".join(f"{i * 0.01:.2f},0,{0.1 * (i % 7)},0\n" for i in range(200))
    path.write_text("time,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n" + rows)
    return path


@pytest.mark.parametrize(("make", "extra", "expected"), [
    (lambda d: (d / "g.csv").write_text("when,gyro_x_rad_s\n0,0\n") and d / "g.csv", [],
     "or give --columns t=COLUMN,...)"),
    (lambda d: (d / "g.dat").write_text("x") and d / "g.dat", [],
     "(give --format csv|cats|altus|tlog|bin|ulog|mcap)"),
])
def test_replay_hints_name_the_flags(tmp_path, monkeypatch, capsys, make, extra, expected):
    monkeypatch.chdir(tmp_path)
    assert main(["replay", str(make(tmp_path)), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "`" not in err, err


def test_replay_event_alignment_hint_names_the_flags(tmp_path, monkeypatch, capsys):
    """No phases and no accelerometer: the error says which flag to use instead, as the
    command line's words ("--align event: ...", "--align auto"), from the library's
    argument references."""
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "rigid-normal", "--duration", "0.5", "--out", "s.csv"]) == 0
    capsys.readouterr()
    rec = _gyro_csv(tmp_path / "g.csv")
    assert main(["replay", str(rec), "--sim", "s.csv", "--align", "event"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("burnout: error: --align event: "), err
    assert "use --align auto or an offset" in err and "`" not in err, err
