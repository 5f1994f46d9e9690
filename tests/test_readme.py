"""The README's Python examples run as written (in order, in one namespace, in a temporary
folder), and its command summary names every subcommand the CLI has."""

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_has_python_examples():
    assert len(python_blocks()) >= 3


def test_readme_python_blocks_run_as_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__readme__"}
    for k, block in enumerate(python_blocks()):
        try:
            exec(compile(block, f"README.md python block {k + 1}", "exec"), namespace)
        except Exception as exc:  # pragma: no cover - the message says which block
            pytest.fail(f"README python block {k + 1} fails: {type(exc).__name__}: {exc}\n{block}")


def test_the_command_summary_lists_every_subcommand():
    from animat.cli import build_parser

    text = README.read_text()
    summary = text[text.index("## The command line") :]
    summary = summary[: summary.index("\n## ", 5)]
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")  # argparse's own API
    for name, p in sub.choices.items():
        assert f"animat {name}" in summary, f"`animat {name}` is missing from the summary"
        for action in p._actions:
            opts = [o for o in action.option_strings if o not in ("-h", "--help")]
            if opts:
                assert any(
                    re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])", summary) for o in opts
                ), f"`animat {name} {opts}` is missing from the summary"


ROOT = README.parent


def test_every_reference_to_a_repository_file_resolves():
    """Code and docs point at files inside the repository: the one architecture document
    is docs/architecture.md, and no path climbs out of the repository."""
    pattern = re.compile(r"\b((?:docs|tests|animat|controllers|robot|sim2real|contract|models)"
                         r"/[\w./-]+\.(?:md|py|dbc|xml|png|json))")  # fmt: skip
    arch_doc = re.compile(r"[\w./-]*architecture\.md", re.IGNORECASE)
    climbs_out = re.compile(r"\.\./\w")
    missing, outside = [], []
    files = [*ROOT.glob("*.md"), *ROOT.glob("docs/**/*.md")]
    for pkg in ("animat", "controllers", "robot", "sim2real", "contract", "models", "tests"):
        files += list((ROOT / pkg).rglob("*.py"))
    for path in files:
        text = path.read_text()
        wrong_doc = [m for m in arch_doc.findall(text) if m != "docs/architecture.md"]
        if wrong_doc or climbs_out.search(text):
            outside.append(str(path.relative_to(ROOT)))
        for ref in pattern.findall(text):
            if not (ROOT / ref.rstrip(".")).exists() and "*" not in ref:
                missing.append(f"{path.relative_to(ROOT)}: {ref}")
    assert (ROOT / "docs/architecture.md").exists()
    assert not outside, outside
    assert not missing, missing
