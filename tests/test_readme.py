"""README.md's examples run as written from the repository root: what they read is the package's data, the
repository's example files or ``relief demo``'s outputs, and its set-up line names every system package CI
installs."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
JOBS = (ROOT / "docs" / "jobs.toml").read_text(encoding="utf-8")
SCENE = (ROOT / "docs" / "scene.toml").read_text(encoding="utf-8")
DEMO = "relief-demo/"


def _blocks(kind: str) -> list[str]:
    return re.findall(rf"```{kind}\n(.*?)```", README, re.S)


def example_inputs() -> set[str]:
    """Every path the README's examples and example files read, relative to the repository root."""
    text = "\n".join(_blocks("bash") + _blocks("python"))
    paths = set(re.findall(r"(?:src/reliefkit/data|docs|relief-demo)/[\w./*-]+", text))
    for folder_file in (JOBS, SCENE):  # relative to docs/
        paths |= {p[3:] for p in re.findall(r"\.\./(?:src/reliefkit/data|relief-demo)/[\w./*-]+", folder_file)}
    return {p.rstrip("/.") for p in paths}


def test_the_set_up_line_names_every_apt_package_ci_installs():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    (install,) = re.findall(r"apt-get install ([^\n>]+)", ci)
    packages = [w for w in shlex.split(install) if not w.startswith("-")]
    (setup,) = [ln for ln in _blocks("bash")[0].splitlines() if "pip install" in ln]
    assert packages and all(f" {p}" in setup for p in packages), (packages, setup)


def test_the_examples_read_the_packages_data_the_repositorys_files_or_the_demos_outputs():
    inputs = example_inputs()
    assert f"{DEMO}brick_height.png" in inputs and "src/reliefkit/data/spot.obj" in inputs
    for path in inputs - {p for p in inputs if p.startswith(DEMO)}:
        assert (ROOT / path).is_file(), path
    # no placeholder (LOW.obj, MAP.png) and no bare file name a new user's shell would not find
    commands = "\n".join(_blocks("bash"))
    assert not re.search(r"\b(LOW|MAP|VEC|OUT|HIGH)\.\w+", commands)
    assert not re.search(r"(?<![/\w.-])(spot|brick|scene|jobs)\.(obj|png|toml)", commands)


def test_the_batch_examples_are_docs_jobs_toml():
    for block in _blocks("toml"):
        assert block in JOBS, block
