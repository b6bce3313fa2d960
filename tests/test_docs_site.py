"""The documentation site: ``mkdocs build --strict`` from docs/ and the docstrings, and every link.

The site is built with warnings as errors (mkdocs.yml's ``validation`` makes a missing page or
anchor a warning); the generated API reference must hold every public name of ``orchestrator``
and ``lvca``; docs/index.md must list every page in the order of the site's navigation; and every
relative link of README.md and docs/ must name a file that exists and, where it gives one, an
anchor of that page, as the site (python-markdown's toc) and GitHub both spell it.
"""
from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import markdown
import pytest
import yaml

import lvca
import orchestrator

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
DIRECTIVE = re.compile(r"^::: ([\w.]+)$", re.M)
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)


def pages() -> list[Path]:
    """The pages of the site: docs/**/*.md but npm's packages (mkdocs.yml's exclude_docs)."""
    return sorted(p for p in DOCS.rglob("*.md") if "node_modules" not in p.relative_to(DOCS).parts)


def prose(text: str) -> str:
    """The text outside fenced code blocks and inline code, where links are links."""
    return CODE.sub("", FENCE.sub("", text))


def site_anchors(text: str) -> set[str]:
    """The ids the site gives a page: its headings' toc slugs and any explicit ids."""
    html = markdown.markdown(text, extensions=["toc", "attr_list", "tables", "fenced_code"])
    return set(re.findall(r'\bid="([^"]+)"', html))


def github_anchors(text: str) -> set[str]:
    """The anchors GitHub gives a page's headings (lower case, punctuation dropped, spaces to -)."""
    seen: dict[str, int] = {}
    out = set(re.findall(r'<a (?:id|name)="([^"]+)"', text))
    for heading in HEADING.findall(FENCE.sub("", text)):
        plain = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "")
        slug = re.sub(r"[^\w\- ]", "", plain.lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def broken_links(files: list[Path]) -> list[str]:
    """Every relative link of `files` whose file or anchor does not exist, as 'file: target (why)'."""
    problems = []
    for source in files:
        text = source.read_text(encoding="utf-8")
        for target in LINK.findall(prose(text)):
            if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto: ...
                continue
            path_part, _, anchor = target.partition("#")
            page = (source.parent / path_part).resolve() if path_part else source
            where = f"{source.relative_to(ROOT)}: {target}"
            if not page.exists():
                problems.append(f"{where} (no file {page.relative_to(ROOT) if page.is_relative_to(ROOT) else page})")
                continue
            if anchor and page.suffix == ".md":
                body = page.read_text(encoding="utf-8")
                generated = set(DIRECTIVE.findall(body))  # mkdocstrings' entries, on the site only
                spellings = [("the site", site_anchors(body) | generated)]
                if not generated:
                    spellings.append(("GitHub", github_anchors(body)))
                for name, anchors in spellings:
                    if anchor not in anchors:
                        problems.append(f"{where} (no anchor #{anchor} in {page.name} for {name})")
    return problems


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    site = tmp_path / "site"
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(ROOT / "mkdocs.yml"),
                             "-d", str(site)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    # the API reference is generated from the docstrings: every public name has its entry, with its docstring
    api = (site / "reference" / "orchestrator.html").read_text(encoding="utf-8")
    entries = DIRECTIVE.findall((DOCS / "reference" / "orchestrator.md").read_text(encoding="utf-8"))
    documented = {}
    for entry in entries:
        module, _, attr = entry.rpartition(".")
        documented[id(getattr(importlib.import_module(module), attr))] = entry
        assert f'id="{entry}"' in api, f"{entry} has no entry on the built page"
    for name in orchestrator.__all__:
        assert id(getattr(orchestrator, name)) in documented, \
            f"orchestrator.{name} is public (orchestrator.__all__) but has no ::: entry in docs/reference/orchestrator.md"
    filt = (site / "reference" / "lvca.html").read_text(encoding="utf-8")
    for name in lvca.__all__:
        assert f'id="lvca.{name}"' in filt, f"lvca.{name} is missing from the generated docs/reference/lvca.md"
    assert "assert_matches_reference" in (site / "reference" / "testing.html").read_text(encoding="utf-8")
    # the docstrings' Sphinx roles (lvca's :func:`lvca_filter`, ...) are rendered as code (docs/hooks/sphinx_roles.py)
    for html in (site / "reference").glob("*.html"):
        text = html.read_text(encoding="utf-8")
        assert not re.search(r":(func|class|meth|attr|mod|data|exc):", text), f"{html.name} shows a Sphinx role"
    assert "<code>lvca_filter</code>" in filt and "<code>Scenario</code>" in api


def test_the_readme_is_a_front_door():
    """At most 200 lines, opening with the set-up, main job and test commands that .ci/run runs."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 200
    block = re.search(r"```sh\n(.*?)```", readme, re.S).group(1)
    commands = [line.partition("  #")[0].strip() for line in block.splitlines() if line.strip()]
    assert commands == ['pip install -e ".[test]"', "lvca run && lvca plot", "python -m pytest"]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert commands[0] in ci and commands[2] in ci, ".ci/run must run the README's set-up and test commands"


def test_the_index_lists_every_page_in_the_order_of_the_nav():
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    listed = re.findall(r"^- \[[^\]]+\]\(([^)#]+)\)", index, flags=re.M)
    on_disk = sorted(str(p.relative_to(DOCS)) for p in pages())
    assert sorted(listed) == on_disk, f"docs/index.md lists {sorted(set(listed) ^ set(on_disk))} wrongly"

    def leaves(node):
        if isinstance(node, str):
            yield node
        elif isinstance(node, dict):
            for value in node.values():
                yield from leaves(value)
        else:
            for item in node:
                yield from leaves(item)

    nav = list(leaves(yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))["nav"]))
    assert nav == listed, "mkdocs.yml's nav is not in docs/index.md's order"


def test_every_relative_link_resolves():
    problems = broken_links([ROOT / "README.md", *pages()])
    assert not problems, "broken links:\n" + "\n".join(problems)


def test_the_link_checker_finds_a_missing_file_and_a_missing_anchor(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    (tmp_path / "a.md").write_text("# Top\n\n## The `x` key (`lvca run`)\n\nText.\n", encoding="utf-8")
    (tmp_path / "b.md").write_text(
        "[ok](a.md) [ok](a.md#top) [ok](a.md#the-x-key-lvca-run) [ok](https://x.org/#nope) ![ok](a.md)\n"
        "[bad](c.md) [bad](a.md#nope) `[code](c.md)`\n\n```\n[fenced](d.md)\n```\n", encoding="utf-8")
    (tmp_path / "r.md").write_text("# Reference\n\n::: pkg.mod.f\n", encoding="utf-8")
    (tmp_path / "e.md").write_text("[ok](r.md#pkg.mod.f) [bad](r.md#pkg.mod.g)\n", encoding="utf-8")
    problems = broken_links([tmp_path / "b.md", tmp_path / "e.md"])
    assert problems == ["b.md: c.md (no file c.md)", "b.md: a.md#nope (no anchor #nope in a.md for the site)",
                        "b.md: a.md#nope (no anchor #nope in a.md for GitHub)",
                        "e.md: r.md#pkg.mod.g (no anchor #pkg.mod.g in r.md for the site)"]


@pytest.mark.parametrize("heading, site, github", [
    ("Delays (`[robots.delays]`, `filter.site`)", "delays-robotsdelays-filtersite", "delays-robotsdelays-filtersite"),
    ("The haptic loop (`lvca analyze --haptic`)", "the-haptic-loop-lvca-analyze-haptic", "the-haptic-loop-lvca-analyze---haptic"),
])
def test_the_two_slug_spellings(heading, site, github):
    text = f"# {heading}\n"
    assert site in site_anchors(text) and github in github_anchors(text)


def test_lists_render_alike_on_github_and_the_site():
    """python-markdown (the site) nests a list item only at 4 spaces and starts a list only after a
    blank line, where GitHub is lenient: a page written for GitHub alone renders flattened on the site."""
    problems = []
    for page in pages():
        lines, fence = page.read_text(encoding="utf-8").splitlines(), False
        for i, line in enumerate(lines):
            fence ^= line.startswith(("```", "~~~"))
            if fence or i == 0:
                continue
            where = f"{page.relative_to(ROOT)}:{i + 1}"
            if re.match(r" {1,3}[-*] ", line):
                problems.append(f"{where}: a nested item needs 4 spaces of indent")
            previous = lines[i - 1]
            if re.match(r"[-*] |\d+\. ", line) and previous.strip() and not re.match(r"\s*([-*] |\d+\. )|\s+\S", previous):
                problems.append(f"{where}: a list needs a blank line before it")
    assert not problems, "\n".join(problems)
