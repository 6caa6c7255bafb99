"""Driving the tuning page in headless Chromium (selenium), for its browser test and ``cosim.app.redraw``.

Needs the Debian packages ``chromium`` and ``chromium-driver`` and selenium from PyPI
(``pip install -e '.[test]'``); ``missing()`` says what is not there. Chromium is started with
the flags that keep it from reaching for the network (this machine's is closed; without them it
stalls) and a fresh profile folder.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Chromium's flags: headless, no sandbox (CI runs as root), nothing fetched in the background.
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")
CHROMIUM = ("chromium", "chromium-browser", "google-chrome")
DRIVER = "chromedriver"


def missing() -> str | None:
    """What is missing to drive a browser (None: nothing)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install selenium)"
    if not any(shutil.which(c) for c in CHROMIUM):
        return "no chromium (apt-get install chromium)"
    if not shutil.which(DRIVER):
        return "no chromedriver (apt-get install chromium-driver)"
    return None


@contextlib.contextmanager
def chromium(width: int = 1480, height: int = 1000):
    """A headless Chromium (selenium WebDriver) with a fresh profile, quit on leaving."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    opts = webdriver.ChromeOptions()
    opts.binary_location = next(shutil.which(c) for c in CHROMIUM if shutil.which(c))
    for flag in CHROMIUM_FLAGS:
        opts.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="cosim-app-chromium-")
    opts.add_argument(f"--user-data-dir={profile}")
    opts.add_argument(f"--window-size={width},{height}")
    driver = webdriver.Chrome(service=Service(shutil.which(DRIVER)), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def app_server(fmu_dir, experiment: str = "fig7", out_dir=None, timeout: float = 60.0):
    """``python -m cosim app`` in a subprocess on a free loopback port; yields its URL."""
    port = free_port()
    out_dir = out_dir or tempfile.mkdtemp(prefix="cosim-app-out-")
    cmd = [sys.executable, "-m", "cosim", "app", "--fmus", str(fmu_dir), "--port", str(port),
           "--experiment", experiment, "--out", str(out_dir)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=Path(__file__).resolve().parents[2], env=dict(os.environ))
    try:
        end = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"cosim app ended ({proc.returncode}): {proc.stdout.read()}")
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            if time.monotonic() > end:
                raise TimeoutError(f"cosim app did not listen on port {port} within {timeout:g} s")
            time.sleep(0.1)
        yield f"http://127.0.0.1:{port}/"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


# -- the page, as the browser has it ----------------------------------------------------------

_FIND = """
const doc = window.Bokeh && Bokeh.documents.length ? Bokeh.documents[0] : null;
if (!doc) return null;
const model = doc.get_model_by_name(arguments[0]);
if (!model) return null;
"""


def model_text(driver, name: str) -> str | None:
    """The ``text`` of the page's Div ``name`` as the browser holds it."""
    return driver.execute_script(_FIND + "return model.text;", name)


def column(driver, source: str, col: str) -> list | None:
    """Column ``col`` of the ColumnDataSource ``source`` in the browser (None before it exists)."""
    return driver.execute_script(_FIND + "const c = model.data.get ? model.data.get(arguments[1]) : "
                                 "model.data[arguments[1]]; return c ? Array.from(c) : null;", source, col)


def shadow_element(driver, name: str, css: str):
    """The element ``css`` inside the rendered widget named ``name`` (Bokeh draws widgets in shadow DOM)."""
    return driver.execute_script(_FIND + """
for (const root of Bokeh.index) {
  const stack = [root];
  while (stack.length) {
    const v = stack.pop();
    if (v.model === model) return v.shadow_el ? v.shadow_el.querySelector(arguments[1]) :
                                   v.el.shadowRoot.querySelector(arguments[1]);
    if (v.child_views) stack.push(...v.child_views);
  }
}
return null;""", name, css)


def watch(driver, source: str = "series") -> None:
    """Note in the page the time [ms] at which ``source``'s data last changed (``window.__changed``)."""
    driver.execute_script(_FIND + """
window.__changed = 0;
if (!window.__watching) {
  window.__watching = true;
  model.change.connect(() => { window.__changed = performance.now(); });
  model.properties.data.change.connect(() => { window.__changed = performance.now(); });
}
return true;""", source)


def now(driver) -> float:
    """The page's clock [ms]."""
    return driver.execute_script("return performance.now();")


def changed_since(driver, t0: float) -> bool:
    return driver.execute_script("return window.__changed > arguments[0];", t0)


def wait_for(predicate, timeout: float = 30.0, every: float = 0.02):
    """Poll ``predicate()`` until it is truthy (its value) or ``timeout`` [s] passes (None)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = predicate()
        if v:
            return v
        time.sleep(every)
    return None


def marks(claims_html: str) -> list[str]:
    """The PASS/FAIL marks of the claims Div, in order."""
    import re
    return re.findall(r">(PASS|FAIL)</b>", claims_html or "")
