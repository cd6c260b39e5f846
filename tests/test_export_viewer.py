"""The run viewer: one self-contained HTML page, rendered by headless Chromium."""

import json
import re
import shutil
import subprocess

import pytest

pytest.importorskip("bokeh")

# Injected at the top of a copy of the page: records every JavaScript error (uncaught or
# logged by Bokeh) and, once loaded, what Bokeh rendered, into an attribute of <body>
# that --dump-dom prints.
PROBE = """<script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push(String(e.message)));
window.addEventListener('unhandledrejection', e => window.__errors.push(String(e.reason)));
const __ce = console.error;
console.error = function (...a) { window.__errors.push(a.map(String).join(' ')); __ce.apply(console, a); };
function __report() {
  let canvases = 0;
  const walk = r => r.querySelectorAll('*').forEach(el => {
    if (el.tagName === 'CANVAS') canvases++;
    if (el.shadowRoot) walk(el.shadowRoot);
  });
  walk(document);
  const views = window.Bokeh && Bokeh.index ? Object.keys(Bokeh.index).length : 0;
  document.body.setAttribute('data-probe', JSON.stringify({views, canvases, errors: window.__errors}));
}
window.addEventListener('load', () => setTimeout(__report, 2000));
</script>"""


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    pytest.skip("no Chromium on this machine (.ci/run installs Debian's chromium package)")


def _render(html_path, tmp_path) -> dict:
    page = tmp_path / f"probe-{html_path.name}"
    page.write_text(html_path.read_text(encoding="utf-8").replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
    out = subprocess.run([_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=10000",
                          "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    m = re.search(r'data-probe="([^"]*)"', out.stdout)
    assert m, f"the page never reported (Chromium exit {out.returncode}): {out.stderr[-2000:]}"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


@pytest.fixture(scope="module")
def page(export_run, tmp_path_factory):
    from snn_rat.export.viewer import write

    return write(export_run, tmp_path_factory.mktemp("view") / "run.html")


def test_page_is_self_contained_and_renders_without_a_javascript_error(page, tmp_path):
    html = page.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=", html), "the page must not load scripts from elsewhere"
    for name in ("grid_0", "place_2", "motion", "color-&gt;motion", "red fraction", "threshold 5"):
        assert name in html or name.replace("&gt;", ">") in html, name
    report = _render(page, tmp_path)
    assert report["errors"] == []
    assert report["views"] >= 1
    assert report["canvases"] >= 6  # the time plots and the path


def test_the_probe_sees_a_broken_page(page, tmp_path):
    """The check above can fail: a page whose document is corrupt reports an error."""
    broken = tmp_path / "broken.html"
    html = page.read_text(encoding="utf-8")
    broken.write_text(re.sub(r'"type":"object","name":"Figure"', '"type":"object","name":"NoSuchModel"', html, count=1),
                      encoding="utf-8")
    report = _render(broken, tmp_path)
    assert report["errors"] and report["canvases"] == 0, report


def test_same_run_same_page(export_run, page, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "again.html"
    subprocess.run([sys.executable, "-m", "snn_rat", "view", str(export_run.path), "-o", str(out)], check=True,
                   capture_output=True)
    assert out.read_bytes() == page.read_bytes()
