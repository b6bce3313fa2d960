"""The station's files: every file the page links is served, and no URL reaches another file."""
import re

import pytest

from orchestrator.live.static import static_file


def test_every_file_the_page_links_is_served_with_its_type():
    html = static_file("/")[0].decode()
    linked = re.findall(r'(?:src|href)="([^":]+)"', html)
    assert linked, "index.html links no script or style sheet"
    for name in linked:
        body, kind = static_file("/" + name.lstrip("./"))
        assert body and kind.startswith({"js": "text/javascript", "css": "text/css"}[name.rsplit(".", 1)[1]])


@pytest.mark.parametrize("path", ["/../board.py", "/..%2Fboard.py", "/station/../../board.py", "/board.py",
                                  "/.hidden.js", "/nothing.js", "/index", "//etc/passwd.html"])
def test_no_other_file_is_served(path):
    assert static_file(path) is None
