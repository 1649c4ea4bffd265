"""The README is a product page a researcher reads in minutes: short, its two commands first (.ci/run
runs them), no machine paths or session wording, links that resolve, and no result typed by hand
outside the block the study generates (studies/reproduction/readme.py puts it between markers)."""

import re
from pathlib import Path

from studies.reproduction.summary import BEGIN, END

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
INSTALL_AND_RUN = "python3.11 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/drake-grasp study"
TESTS = ".venv/bin/pytest -q"

BASH_BLOCK = re.compile(r"^```bash\n(.*?)^```$", re.MULTILINE | re.DOTALL)
MACHINE_PATH = re.compile(r"/(?:work|root|tmp|home)/")
SESSION_WORDING = re.compile(r"this session|today's machine|this session's machine", re.IGNORECASE)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
# A result quoted by hand: a number followed by a percent sign or a duration.
QUOTED_RESULT = re.compile(r"\d(?:[\d,.]*\d)?\s*(?:%|percent\b|min\b|minutes?\b|hours?\b|h\b)")


def _text():
    return README.read_text()


def _outside_generated_block(text: str) -> str:
    """The README without the block between the results markers (the markers kept)."""
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    return head + BEGIN + "\n" + END + tail


def _anchors(markdown: str) -> set[str]:
    """The anchors GitHub gives a markdown file's headings (as tests/test_docs.py's github_anchor)."""
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
            for h in re.findall(r"^#+ (.+)$", markdown, re.MULTILINE)}


def test_the_readme_is_short():
    lines = _text().splitlines()
    assert len(lines) < 250, f"README.md has {len(lines)} lines; move notebook material into docs/"


def test_the_first_two_bash_blocks_are_install_and_run_then_the_tests():
    blocks = [block.strip() for block in BASH_BLOCK.findall(_text())]
    assert blocks[:2] == [INSTALL_AND_RUN, TESTS]
    # .ci/run runs the same two commands (its study at the smoke scale).
    ci = (REPO / ".ci" / "run").read_text()
    assert INSTALL_AND_RUN in ci and TESTS in ci


def test_no_machine_path_or_session_wording_outside_the_generated_block():
    outside = _outside_generated_block(_text())
    lines = outside.splitlines()
    found = [f"{i}: {line}" for i, line in enumerate(lines, 1)
             if MACHINE_PATH.search(line) or SESSION_WORDING.search(line)]
    assert not found, "machine paths or session wording in README.md:\n" + "\n".join(found)


def test_every_relative_link_and_image_resolves():
    text = _text()
    broken = []
    for target in LINK.findall(_outside_generated_block(text)):
        if "://" in target or target.startswith("mailto:"):
            continue
        file, _, anchor = target.partition("#")
        linked = (REPO / file).resolve() if file else README
        if not linked.is_file() or REPO not in linked.parents:
            broken.append(f"link {target}: no such file in the repository")
        elif anchor and linked.suffix == ".md" and anchor not in _anchors(linked.read_text()):
            broken.append(f"link {target}: no heading with that anchor")
    assert not broken, "\n".join(broken)
    assert re.search(r"!\[[^\]]*\]\(docs/figures/[^)]+\.png\)", text), "README.md shows no picture from docs/figures"


def test_results_are_quoted_only_inside_the_generated_block():
    outside = _outside_generated_block(_text())
    quoted = [f"{i}: {m.group()!r} in {line.strip()[:80]!r}" for i, line in enumerate(outside.splitlines(), 1)
              for m in QUOTED_RESULT.finditer(line)]
    assert not quoted, ("numbers with % or a duration outside the README's generated Results; quote them in "
                        "docs/ with the date and command that measured them:\n" + "\n".join(quoted))


def test_the_checks_catch_what_they_are_for():
    sample = f"intro 59 min and 87% here\n{BEGIN}\nfrom /work/runs/x: 61% in 20.3 min\n{END}\nthis session's machine\n"
    outside = _outside_generated_block(sample)
    assert [m.group() for m in QUOTED_RESULT.finditer(outside)] == ["59 min", "87%"]
    assert not MACHINE_PATH.search(outside) and SESSION_WORDING.search(outside)
    assert MACHINE_PATH.search("--out /root/x") and MACHINE_PATH.search("/home/me/data")
    assert not QUOTED_RESULT.search("--trials-per-object 10 --out runs/eval_tv, a 4 mm ball, 106 objects")
    assert LINK.findall("![pic](docs/figures/a.png) and [doc](docs/scale.md#the-paper-scale)") == [
        "docs/figures/a.png", "docs/scale.md#the-paper-scale"]
