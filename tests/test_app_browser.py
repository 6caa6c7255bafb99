"""The tuning page in a real browser: headless Chromium loads it, moves a slider and types into a
field, and sees the plotted data change and a claim's mark follow.

Skips where chromium, chromedriver or selenium are missing (``.ci/run`` installs them). About
30 s here: Chromium's start, the page's first run, two runs after changes.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from cosim.app import browser as B

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "build" / "fmus" / "native"

pytestmark = [
    pytest.mark.skipif(B.missing() is not None, reason=f"no browser to test in: {B.missing()}"),
    pytest.mark.skipif(not (NATIVE / "MaglevPlant.fmu").is_file(),
                       reason="native FMUs not built (python -m build_fmu)"),
]


def _idle(driver):
    return B.wait_for(lambda: (B.model_text(driver, "status") or "").find("ran in") >= 0, 60.0)


def test_moving_a_slider_redraws_the_plots_and_the_claims_follow(tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys
    with B.app_server(NATIVE, "fig7", tmp_path / "saved") as url, B.chromium(1600, 1150) as d:
        d.get(url)
        assert B.wait_for(lambda: "claims of the paper" in (B.model_text(d, "claims") or ""), 60.0), \
            "the page showed no claims"
        assert B.marks(B.model_text(d, "claims")) == ["PASS"] * 4
        gap0 = B.column(d, "series", "gap1")
        assert len(gap0) > 1000
        # to the plant's tab, then drag the mass slider to the right: a heavier magnet
        header = B.shadow_element(d, "groups", ".bk-header")
        tab = d.execute_script("return Array.from(arguments[0].querySelectorAll('.bk-tab'))"
                               ".find(e => e.textContent.startsWith('plant'))", header)
        tab.click()
        handle = B.shadow_element(d, "knob:plant.m", ".noUi-handle")
        B.watch(d)
        t0 = B.now(d)
        ActionChains(d).click_and_hold(handle).move_by_offset(40, 0).release().perform()
        assert B.wait_for(lambda: B.changed_since(d, t0), 60.0), "the plotted data did not change"
        assert _idle(d)
        gap1 = B.column(d, "series", "gap1")
        mass = float(B.shadow_element(d, "field:plant.m", "input").get_attribute("value"))
        assert mass > 6.8
        # heavier: under zero-power control the magnet settles closer to the track
        assert sum(gap1[:500]) / 500 < sum(gap0[:500]) / 500 - 0.01
        marks = B.marks(B.model_text(d, "claims"))
        assert marks[0] == "FAIL" and len(marks) == 4   # "levitates at about 5.5 mm" followed the mass
        # a typed value: back to the nominal mass, the claim passes again
        field = B.shadow_element(d, "field:plant.m", "input")
        field.clear()
        t1 = B.now(d)
        field.send_keys("6.7", Keys.ENTER)
        assert B.wait_for(lambda: B.changed_since(d, t1), 60.0)
        assert B.wait_for(lambda: B.marks(B.model_text(d, "claims")) == ["PASS"] * 4, 60.0)
        assert B.column(d, "series", "gap1") == pytest.approx(gap0, abs=0.0)
        # a typed value out of range: its message on the page, the data stay
        field.clear()
        field.send_keys("5000", Keys.ENTER)
        assert B.wait_for(lambda: "out of its range" in (B.model_text(d, "status") or ""), 30.0)
        assert B.column(d, "series", "gap1") == pytest.approx(gap0, abs=0.0)
        assert B.wait_for(lambda: field.get_attribute("value") == "6.7", 10.0)   # back at the value in force
        d.save_screenshot(str(tmp_path / "app.png"))
