"""The package as ROS 2 tooling sees it: colcon build, installed executables, light imports."""

import os
import shutil
import subprocess
import sys
import textwrap
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from dragline_perception import cli

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
PACKAGE = "dragline_perception"
MESSAGES = ("Detection", "DetectionArray", "MatchedObject", "MatchedObjectArray")
# Not copied for the build: outputs, environments and caches.
TOP_LEVEL_SKIP = {".venv", "build", "install", "log", "runs", ".git"}
ANYWHERE_SKIP = {"__pycache__", ".pytest_cache", ".ruff_cache"}


def _ignore(directory: str, names: list[str]) -> set[str]:
    skipped = {n for n in names if n in ANYWHERE_SKIP or n.endswith(".egg-info")}
    if Path(directory) == REPO:
        skipped |= TOP_LEVEL_SKIP & set(names)
    return skipped


def _run(args, cwd, env=None, timeout=120):
    return subprocess.run(
        args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    """``colcon build`` of a copy of the repository; returns the workspace folder."""
    workspace = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(REPO, workspace, ignore=_ignore, dirs_exist_ok=True)
    env = {**os.environ, "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    assert shutil.which("colcon", path=env["PATH"]), f"colcon is not installed in {VENV_BIN}"
    result = _run(["colcon", "build"], cwd=workspace, env=env)
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout}\n{result.stderr}"
    return workspace


def _sourced(workspace: Path, command: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    script = f"source {workspace}/install/setup.bash && {command}"
    return _run(["bash", "-c", script], cwd=cwd, env=env)


def test_colcon_installs_share_files(colcon_install):
    prefix = colcon_install / "install" / PACKAGE
    share = prefix / "share" / PACKAGE
    assert (share / "package.xml").read_text() == (REPO / "package.xml").read_text()
    for name in MESSAGES:
        assert (share / "msg" / f"{name}.msg").is_file()
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / "scenarios").is_dir()
    for executable in ("detector", "dragline"):
        assert os.access(prefix / "lib" / PACKAGE / executable, os.X_OK)


def test_installed_detector_prints_usage(colcon_install):
    result = _sourced(
        colcon_install,
        f"install/{PACKAGE}/lib/{PACKAGE}/detector --help",
        cwd=colcon_install,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage: detector")
    assert "DragNet stereo detector node" in result.stdout
    assert "--ros-args" in result.stdout


def test_installed_packages_and_definitions_come_from_the_install(colcon_install, tmp_path):
    probe = (
        "import dragline_perception, dragline_sim; "
        "from dragline_perception import interfaces; "
        "print(dragline_perception.__file__); print(dragline_sim.__file__); "
        "print(interfaces.msg_dir())"
    )
    result = _sourced(colcon_install, f"python -c '{probe}'", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    site = colcon_install / "install" / PACKAGE / "lib"
    perception, sim, msg = (Path(line) for line in result.stdout.split())
    assert perception.is_relative_to(site) and sim.is_relative_to(site)
    assert msg == colcon_install / "install" / PACKAGE / "share" / PACKAGE / "msg"


@pytest.mark.parametrize(
    "module",
    [
        "dragline_sim",
        "dragline_perception",
        "dragline_perception.cli",
        "dragline_perception.interfaces",
        "dragline_perception.node",
    ],
)
def test_import_pulls_in_neither_rclpy_nor_torch(module):
    code = textwrap.dedent(
        f"""
        import sys
        import {module}
        heavy = sorted({{"rclpy", "torch"}} & set(sys.modules))
        assert not heavy, f"importing {module} imported {{heavy}}"
        """
    )
    result = _run([sys.executable, "-c", code], cwd=REPO)
    assert result.returncode == 0, result.stderr


def test_dragline_help_lists_subcommands():
    script = VENV_BIN / "dragline"
    assert script.is_file(), f"{script} is missing: install the package (make test does)"
    result = _run([str(script), "--help"], cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage: dragline")
    registered = cli.commands()
    assert {"demo", "sim", "sim-demo", "loop", "replay"} <= set(registered)
    text = "".join(result.stdout.split())  # argparse wraps long help lines, also at hyphens
    for name, entry in registered.items():
        assert name in result.stdout
        help_line = cli.help_line(entry)
        assert help_line and "".join(help_line.split()) in text, (name, help_line)
    assert "themainjobonitsembeddeddefaults" in text


@pytest.fixture
def scratch_modules(tmp_path, monkeypatch):
    """Modules under tmp_path registered as subcommands, to exercise the dispatcher."""
    (tmp_path / "scratch_echo.py").write_text(
        textwrap.dedent(
            """
            import argparse
            calls = []

            def main(argv):
                parser = argparse.ArgumentParser(prog="dragline echo")
                parser.add_argument("--times", type=int, default=1)
                parser.add_argument("words", nargs="*")
                calls.append(argv)
                parser.parse_args(argv)
                return 7
            """
        )
    )
    (tmp_path / "scratch_broken.py").write_text("import scratch_no_such_dependency\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registered = dict(cli.commands())
    for name, value in {
        "echo": "scratch_echo:main",
        "ghost": "scratch_pkg.ghost:main",
        "nofunc": "scratch_echo:run",
        "broken": "scratch_broken:main",
    }.items():  # as another installed package's entry points would add them
        registered[name] = EntryPoint(name, value, cli.GROUP)
    monkeypatch.setattr(cli, "commands", lambda: registered)
    yield
    sys.modules.pop("scratch_echo", None)
    sys.modules.pop("scratch_broken", None)


def test_subcommand_gets_its_own_argv_and_exit_code(scratch_modules):
    assert cli.main(["echo", "--times", "2", "a", "b"]) == 7
    assert sys.modules["scratch_echo"].calls == [["--times", "2", "a", "b"]]


def test_subcommand_help_is_its_own(scratch_modules, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["echo", "--help"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.startswith("usage: dragline echo [-h] [--times TIMES]")


def test_missing_subcommand_module_is_a_message_not_a_traceback(scratch_modules, capsys):
    assert cli.main(["ghost", "--anything"]) == 1
    err = capsys.readouterr().err
    assert (
        err == "dragline: error: 'dragline ghost' is not available: module scratch_pkg.ghost "
        "is not installed\n"
    )
    assert cli.main(["nofunc"]) == 1
    assert "scratch_echo has no function run" in capsys.readouterr().err


def test_missing_dependency_of_a_subcommand_is_not_hidden(scratch_modules):
    with pytest.raises(ModuleNotFoundError, match="scratch_no_such_dependency"):
        cli.main(["broken"])


def test_unknown_or_no_subcommand():
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["no-such-command"])
    assert exit_info.value.code == 2
    assert cli.main([]) == 2
