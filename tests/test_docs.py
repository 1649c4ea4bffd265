"""References a reader can follow: every document that a comment or docstring names is in the
repository, every issue it cites has its entry in docs/decisions.md, and the docs' own links and
file names resolve."""

import ast
import io
import re
import tokenize
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"
PYTHON_DIRS = ("drake_grasp", "training", "studies", "benchmarks", "tests", "models", "scenarios")
# Model files and the scene cite documents in their comments; pyproject.toml in its `#` lines.
TEXT_SUFFIXES = (".sdf", ".yaml", ".xml")
# Markdown files that the commands write into their output folders: docstrings describe them,
# they are not documents to look up (test_written_markdown_names_are_written_by_the_code checks).
WRITTEN_MARKDOWN = {"report.md", "results.md", "table1.md", "table2.md", "learning_curves.md", "ablations.md",
                    "calibration.md", "markers.md", "slip.md"}

DOCUMENT = re.compile(r"[\w./-]*\w\.md\b")
ISSUE = re.compile(r"\bissues?\s+#?(\d+)", re.IGNORECASE)
DECISION_HEADING = re.compile(r"^#+ .*\(issue (\d+)\)\s*$", re.MULTILINE)
MARKDOWN_LINK = re.compile(r"\]\(([^)\s]+)\)")
REPO_PATH = re.compile(r"`((?:drake_grasp|training|studies|benchmarks|tests|models|scenarios)/[\w/.-]+\.\w+)`")


def python_prose(source: str):
    """(line, text) of every comment and docstring: the prose of a module, never its strings."""
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            yield token.start[0], token.string
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            if node.body and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant) \
                    and isinstance(node.body[0].value.value, str):
                yield node.body[0].lineno, node.body[0].value.value


def _prose_of(path: Path):
    text = path.read_text()
    if path.suffix == ".py":
        return python_prose(text)
    if path.name == "pyproject.toml":
        return ((i, line.split("#", 1)[1]) for i, line in enumerate(text.splitlines(), 1) if "#" in line)
    return enumerate(text.splitlines(), 1)


def _code_files():
    for folder in PYTHON_DIRS:
        for path in sorted((REPO / folder).rglob("*")):
            if path.suffix == ".py" or path.suffix in TEXT_SUFFIXES:
                yield path
    yield REPO / "pyproject.toml"


def _cited(pattern):
    """[(where, match)] of pattern over the prose of every code file."""
    found = []
    for path in _code_files():
        for line, text in _prose_of(path):
            found += [(f"{path.relative_to(REPO)}:{line}", match) for match in pattern.finditer(text)]
    return found


def document_exists(name: str) -> bool:
    """A document named in code resolves from the repository root or from docs/."""
    name = name.removeprefix("./")
    return (REPO / name).is_file() or (DOCS / name).is_file() or Path(name).name in WRITTEN_MARKDOWN


def decision_issues() -> set[int]:
    return {int(n) for n in DECISION_HEADING.findall((DOCS / "decisions.md").read_text())}


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a markdown heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_documents_named_in_comments_and_docstrings_exist():
    missing = [f"{where}: {match.group()}" for where, match in _cited(DOCUMENT) if not document_exists(match.group())]
    assert not missing, "documents not in the repository (add them to docs/ or fix the name):\n" + "\n".join(missing)


def test_cited_issues_have_an_entry_in_decisions():
    entries = decision_issues()
    texts = [(where, m) for where, m in _cited(ISSUE)]
    texts += [(f"README.md:{i}", m) for i, line in enumerate((REPO / "README.md").read_text().splitlines(), 1)
              for m in ISSUE.finditer(line)]
    missing = [f"{where}: {match.group()}" for where, match in texts if int(match.group(1)) not in entries]
    assert not missing, ("issues cited without a docs/decisions.md entry headed '(issue N)'; cite the entry's "
                         "heading instead, or add the entry:\n" + "\n".join(missing))


def test_written_markdown_names_are_written_by_the_code():
    literals = set()
    for folder in ("drake_grasp", "training", "studies"):
        for path in (REPO / folder).rglob("*.py"):
            literals |= {node.value for node in ast.walk(ast.parse(path.read_text()))
                         if isinstance(node, ast.Constant) and isinstance(node.value, str)}
    assert WRITTEN_MARKDOWN <= literals


def test_docs_links_and_file_names_resolve():
    broken = []
    for doc in sorted(DOCS.glob("*.md")):
        text = doc.read_text()
        for target in MARKDOWN_LINK.findall(text):
            if "://" in target:
                continue
            file, _, anchor = target.partition("#")
            linked = (doc.parent / file).resolve() if file else doc
            if not linked.exists():
                broken.append(f"{doc.name}: link {target}")
            elif anchor and linked.suffix == ".md":
                headings = re.findall(r"^#+ (.+)$", linked.read_text(), re.MULTILINE)
                if anchor not in {github_anchor(h) for h in headings}:
                    broken.append(f"{doc.name}: anchor {target}")
        broken += [f"{doc.name}: file {path}" for path in REPO_PATH.findall(text) if not (REPO / path).exists()]
    assert not broken, "\n".join(broken)


def test_the_checks_read_comments_and_docstrings_but_not_strings():
    source = '"""Module text citing issue 41."""\nx = "see missing.md"  # as notes.md says\n'
    prose = " ".join(text for _, text in python_prose(source))
    assert [m.group(1) for m in ISSUE.finditer(prose)] == ["41"]
    assert [m.group() for m in DOCUMENT.finditer(prose)] == ["notes.md"]
    assert document_exists("hardware.md") and document_exists("docs/hardware.md")
    assert not document_exists("DEVELOPERS.md")
    assert github_anchor("Closed-loop grasp selection (issue 7)") == "closed-loop-grasp-selection-issue-7"
    assert github_anchor("Python 3.11 with drake 1.51.1") == "python-311-with-drake-1511"
