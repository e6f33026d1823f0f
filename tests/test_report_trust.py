"""Issue 22: the report escapes everything and embeds only files it checked.

Hostile names come from a generator of file names and labels with markup (HTML tags, Markdown
emphasis, links, images, table pipes, entities, line breaks); every rendered page is parsed and
must hold no element, attribute or resource the report did not make itself.
"""

from __future__ import annotations

import json
import shutil
from html.parser import HTMLParser
from pathlib import Path

import h5py
import pytest

from conftest import CONFIGS, run_cli, simulated_measurement

HOSTILE = ["<img src=x onerror=alert(1)>", "<script>alert(1)</script>", "a|b", "*em* _u_ `c`", "[l](http://e.example)",
           "![i](http://e.example/x.png)", "&lt;b&gt;", "# h", "- item", "1. one", "x\ny", "<details>"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A measured set (a 12R PRB) and a compare artifact of two models, both under a hostile file name."""
    d = tmp_path_factory.mktemp("rep")
    bad = "<img src=x onerror=alert(1)>"
    simulated_measurement(d, out=f"{bad}meas.h5")
    labels = [json.dumps(x) for x in ("a | b *c* [x](http://e.example) <b>bold</b>", "3R &amp; <i>")]
    (d / "cmp.yaml").write_text(f"catheter: catheter.yaml\nmeasured: '{bad}meas.h5'\nmodels:\n"
                                f"  - {{label: {labels[0]}, model: {{type: prb, n: 3}}}}\n"
                                f"  - {{label: {labels[1]}, model: {{type: prb, n: 6}}}}\n"
                                "figures: {time_indices: [2]}\n")
    r = run_cli("compare", "cmp.yaml", "-o", f"{bad}.h5", cwd=d)  # figures recorded relative to d
    assert r.returncode == 0, r.stderr
    return d, bad


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.attrs, self.cells = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs += [(tag, k, v or "") for k, v in attrs]


def _assert_clean(html: str, n_images: int) -> None:
    page = _Page()
    page.feed(html)
    allowed = {"html", "head", "meta", "title", "style", "body", "h1", "h2", "p", "em", "strong", "table", "thead",
               "tbody", "tr", "th", "td", "img", "details", "summary", "code", "pre", "!doctype"}
    assert set(page.tags) <= allowed, set(page.tags) - allowed
    assert page.tags.count("img") == n_images
    for tag, k, v in page.attrs:
        assert k in ("lang", "charset", "src", "alt", "style") or (tag, k, v) in (("meta", "name", "generator"),
                                                                           ("meta", "content", "mricath report")), (tag, k)
        if k == "src":
            assert v.startswith("data:image/png;base64,"), v[:60]
    assert page.tags.count("strong") == 0 and "<b>" not in html and "<i>" not in html


def _rep(d: Path, name: str, **fields) -> Path:
    p = d / name
    p.write_text("".join(f"{k}: {json.dumps(v)}\n" for k, v in fields.items()))
    return p


def test_report_escapes_hostile_file_names_and_labels(study, tmp_path):
    """Run from another directory: paths relative to the config, figures found beside compare.h5."""
    d, bad = study
    cfg = _rep(d, "rep.yaml", title="T <script>x</script> | *t*", compare=f"{bad}.h5", measured=f"{bad}meas.h5")
    out = d / "out"
    r = run_cli("report", cfg, "-o", out / f"{bad}.md", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    html = (out / f"{bad}.html").read_text()
    md = (out / f"{bad}.md").read_text()
    _assert_clean(html, n_images=3)
    import re

    assert not re.search(r"(?<!\\)<img", md) and "\\<img src=x onerror=alert(1)\\>" in md
    # the label with Markdown stays one cell: every body row of the models table has as many cells as its header
    from markdown_it import MarkdownIt

    toks = MarkdownIt("commonmark", {"html": True}).enable("table").parse(md)
    assert all(t.content.startswith(("<details>", "</details>")) for t in toks if t.type in ("html_block", "html_inline"))
    assert not [t for t in toks if t.type == "inline" and any(c.type in ("link_open", "html_inline") for c in t.children or [])]
    models = [blk.split("</table>")[0] for blk in html.split("<table>") if "mean tip error (mm)" in blk][0]
    rows = models.split("</thead>")[1].split("<tr>")[1:]
    n_head = len(re.findall(r"<th[ >]", models.split("</thead>")[0]))
    assert rows and n_head >= 6 and all(len(re.findall(r"<td[ >]", r_)) == n_head for r_ in rows)
    assert "a | b *c* [x](http://e.example) &lt;b&gt;bold&lt;/b&gt;" in html


@pytest.mark.parametrize("figures", [{"fig4_tip_error": "<script>alert(1)</script>.png"},
                                     {"fig4_tip_error": "http://evil.example/x.png"},
                                     {"fig4_tip_error": "//evil.example/x.png"},
                                     {"fig4_tip_error": "data:image/png;base64,AAAA"},
                                     {"fig4_tip_error": "javascript:alert(1)"},
                                     {"fig4_tip_error": "missing.png"},
                                     {"fig4_tip_error": 5},
                                     {"x": "x.txt"}])
def test_received_figure_references_must_be_files_beside_the_artifact(study, tmp_path, figures):
    d, bad = study
    cmp = tmp_path / "cmp.h5"
    shutil.copy(d / f"{bad}.h5", cmp)
    with h5py.File(cmp, "r+") as f:
        f.attrs["figures"] = json.dumps(figures)
    cfg = _rep(tmp_path, "rep.yaml", compare=str(cmp))
    r = run_cli("report", cfg, "-o", tmp_path / "report.md")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "figures" in r.stderr, r.stderr
    assert not (tmp_path / "report.md").exists() and not (tmp_path / "report.html").exists()


def test_extra_figures_must_be_image_files_inside_the_report_or_config_folder(study, tmp_path):
    d, bad = study
    png = next(d.glob("*_fig4_tip_error.png"))
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(png, outside / "o.png")
    inside = tmp_path / "cfgdir"
    inside.mkdir()
    shutil.copy(png, inside / f"{bad}.png")
    (inside / "fake.png").write_text("<svg onload=alert(1)>")
    ok = _rep(inside, "ok.yaml", extra_figures=[f"{bad}.png"])
    r = run_cli("report", ok, "-o", inside / "r.md")
    assert r.returncode == 0, r.stderr
    _assert_clean((inside / "r.html").read_text(), n_images=1)
    for refs in (["http://evil.example/x.png"], [str(outside / "o.png")], ["fake.png"], ["../outside/o.png"]):
        cfg = _rep(inside, "bad.yaml", extra_figures=refs)
        r = run_cli("report", cfg, "-o", inside / "bad.md")
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, (refs, r.stderr)
        assert not (inside / "bad.md").exists()


def test_tampered_actuate_without_tip_errors_is_one_line(tmp_path):
    """Item 7: an actuate.h5 that lists evaluated models but lacks evaluation/tip_error_mm."""
    for f in ("actuate_circle_ci.yaml", "catheter.yaml", "prb_3r_star_paper.yaml"):
        shutil.copy(CONFIGS / f, tmp_path / f)
    r = run_cli("actuate", tmp_path / "actuate_circle_ci.yaml", "-o", tmp_path / "act.h5", "--set", "path.circle.n_points=4",
                "--set", "output.figures=false", "--set", "output.currents_csv=false",
                "--set", "evaluate_models=[{type: prb, n: 6}]")
    assert r.returncode in (0, 3), r.stderr
    with h5py.File(tmp_path / "act.h5", "r+") as f:
        assert "evaluation/labels" in f
        del f["evaluation/tip_error_mm"]
    cfg = _rep(tmp_path, "rep.yaml", actuate="act.h5")
    r = run_cli("report", cfg, "-o", tmp_path / "report.md")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "evaluation/tip_error_mm" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_escape_is_literal_for_generated_text():
    """Generated strings (the hostile alphabet) render to exactly their text, one paragraph, no markup."""
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from markdown_it import MarkdownIt

    from mricath_cli.stages.report import _esc

    md = MarkdownIt("commonmark", {"html": True}).enable("table")
    alphabet = st.sampled_from(list("<>&*_`[]()!#|-+=.\\~\"' \n\tab1/:;") + HOSTILE)

    @settings(max_examples=300, deadline=None)
    @given(st.lists(alphabet, min_size=1, max_size=12).map("".join))
    def check(text):
        toks = md.parse(_esc(text))
        want = " ".join(text.replace("\t", " ").split())
        if not want:
            return
        assert [t.type for t in toks] == ["paragraph_open", "inline", "paragraph_close"], (text, _esc(text))
        kids = toks[1].children
        assert {c.type for c in kids} <= {"text", "softbreak"}, (text, [c.type for c in kids])
        got = "".join(c.content for c in kids)
        assert " ".join(got.split()) == want, (text, got)

    check()
