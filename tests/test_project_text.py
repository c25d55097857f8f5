"""The project's text: dated for a reader, and its documents' links and paths point somewhere.

- No file of the repository dates anything by a numbered or relative work period of the people
  who wrote it: a reader needs a date, a commit or a version instead.
- Every relative Markdown link and image of ``README.md`` and ``docs/*.md`` resolves to a file
  (and, for ``file.md#anchor``, to one of its headings).
- Every repository path that those documents name (``src/...``, ``docs/...``, ``tests/...``,
  ``benchmarks/...``, ``scripts/...``, or a module path under the package such as
  ``sim/robot.py``) exists, so a move of a file cannot leave the documents pointing at its old place.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

WORK_PERIOD = re.compile(
    r"\bsessions?[\s_-]*\d"  # a numbered one, also "...-8 fix", "...s 4-6", "...'s" forms
    r"|\b(?:this|that|next|previous|last|earlier|later|same|one)\s+sessions?\b"  # a relative one
    r"|\bthe\s+session's\b",
    re.IGNORECASE,
)
"""A work period named by its number or relative to the writer's own; process sessions
(``start_new_session``, a Ray driver's session id) do not match."""

BINARY_SUFFIXES = {".pt", ".png", ".gif", ".mp4", ".jpg", ".jpeg", ".zip", ".pkl", ".npz", ".npy",
                   ".gz", ".tar", ".pdf"}

DOC_PATH = re.compile(
    r"(?<![\w/.-])((?:src|docs|tests|benchmarks|scripts)/[\w./-]*\w\.(?:py|toml|md|json|xml|png|gif|sh|csv))\b")
"""A repository path named in a document (from the repository root)."""

PACKAGE_PATH = re.compile(
    r"(?<![\w/.-])((?:sim|envs|control|agents|training|experiments|bench|integrations|cli|export|deploy)/[\w/]*\w\.py)\b")
"""A module path named relative to ``src/flipper_rl/`` (or a test path relative to ``tests/``)."""

LINK = re.compile(r"!?\[[^\]]*\]\(\s*([^)\s]+)(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
INLINE_CODE = re.compile(r"`[^`\n]*`")


def _repo_files() -> list[Path]:
    """Tracked files and untracked ones git does not ignore (what the next commit may hold)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=ROOT, check=True, capture_output=True).stdout
    paths = sorted({ROOT / p for p in out.decode().split("\0") if p})
    return [p for p in paths if p.is_file()]


def _text(path: Path) -> str | None:
    if path.suffix.lower() in BINARY_SUFFIXES:
        return None
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _documents() -> list[Path]:
    return [p for p in _repo_files()
            if p == ROOT / "README.md" or (p.parent == ROOT / "docs" and p.suffix == ".md")]


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped, spaces -> '-'."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    body = FENCE.sub("", path.read_text(encoding="utf-8"))
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.*?)\s*#*\s*$", body, re.MULTILINE)}


def test_no_file_dates_anything_by_a_work_session():
    files = _repo_files()
    assert len(files) > 50, "git ls-files found too few files: is this a git checkout?"
    hits = []
    for path in files:
        text = _text(path)
        if text is None:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if WORK_PERIOD.search(line):
                hits.append(f"{_rel(path)}:{n}: {line.strip()[:160]}")
    assert not hits, ("numbered or relative work sessions (write a date, a commit or a version):\n"
                      + "\n".join(hits))


def test_the_pattern_catches_work_sessions_and_not_process_sessions():
    numbered = ["in session" + " 8", "Session" + " 7's machine", "the session" + "-8 fix", "(sessions" + " 4-6)"]
    relative = ["what this " + "session's time allowed", "Not investigated this " + "session.",
                "on that " + "session's machine", "interleaved in one " + "session"]
    for text in numbered + relative:
        assert WORK_PERIOD.search(text), text
    for text in ["start_new_session=True", "kill its session, not every Ray", "self.session_t0",
                 "every process of session ``sid``", "_kill_session(proc.pid)"]:
        assert not WORK_PERIOD.search(text), text


def test_every_relative_link_of_the_documents_resolves():
    broken = []
    for doc in _documents():
        # code is not Markdown: blank it out, keeping the line count for the messages
        body = FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), doc.read_text(encoding="utf-8"))
        body = INLINE_CODE.sub("``", body)
        for m in LINK.finditer(body):
            target = m.group(1).strip("<>")
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):  # http:, https:, mailto:
                continue
            path_part, _, anchor = target.partition("#")
            dest = (doc.parent / path_part).resolve() if path_part else doc
            where = f"{_rel(doc)}:{body.count(chr(10), 0, m.start()) + 1}"
            if not dest.exists():
                broken.append(f"{where}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor.lower() not in _anchors(dest):
                broken.append(f"{where}: {target} (no heading #{anchor})")
    assert not broken, "broken links:\n" + "\n".join(broken)


@pytest.mark.parametrize("doc", _documents(), ids=_rel)
def test_every_repository_path_a_document_names_exists(doc):
    missing = []
    for n, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
        for m in DOC_PATH.finditer(line):
            if not (ROOT / m.group(1)).exists():
                missing.append(f"{_rel(doc)}:{n}: {m.group(1)}")
        for m in PACKAGE_PATH.finditer(line):
            rel = m.group(1)
            if not ((ROOT / "src" / "flipper_rl" / rel).exists() or (ROOT / "tests" / rel).exists()):
                missing.append(f"{_rel(doc)}:{n}: {rel} (under src/flipper_rl/ or tests/)")
    assert not missing, "paths that do not exist (moved? renamed?):\n" + "\n".join(missing)


README_MAX_LINES = 200
DOC_MAX_LINES = 300
UNBOUNDED_DOCS = {"docs/results-history.md"}
"""The chronicle of every try may grow; every other page stays a page a reader reads through."""


def test_the_documents_stay_documents():
    """README.md is a front page (at most 200 lines), each docs/*.md at most 300, but the chronicle."""
    too_long = []
    for doc in _documents():
        rel = _rel(doc)
        if rel in UNBOUNDED_DOCS:
            continue
        limit = README_MAX_LINES if rel == "README.md" else DOC_MAX_LINES
        n = len(doc.read_text(encoding="utf-8").splitlines())
        if n > limit:
            too_long.append(f"{rel}: {n} lines (at most {limit})")
    assert not too_long, ("documents past their length (move history to docs/results-history.md, "
                          "link instead of repeating):\n" + "\n".join(too_long))
