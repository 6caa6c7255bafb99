"""The tuning page without a browser: its knobs and their checks, the runner (one simulation at a
time, the newest request cancelling the running one), bad input keeping the last good result, the
saved command line giving the same run, and the server's address.

The page's document is driven in-process (its widgets set from Python, the runner's results
handed over at once instead of on a server's next tick); ``tests/test_app_browser.py`` drives it
in Chromium.
"""
from __future__ import annotations

import builtins
import shlex
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.app import knobs as K
from cosim.app.runner import Request, Runner

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "build" / "fmus" / "native"

pytestmark = pytest.mark.skipif(not (NATIVE / "MaglevPlant.fmu").is_file(),
                                reason="native FMUs not built (python -m build_fmu)")


@pytest.fixture(scope="module")
def knobs():
    return K.knobs_for(NATIVE)


# -- knobs from the model descriptions -------------------------------------------------------

def test_knobs_take_range_unit_and_start_from_the_model_description(knobs):
    variables = K.model_variables(NATIVE)
    fmu_knobs = [k for k in knobs.values() if not k.name.startswith(("scenario.", "weak."))]
    assert {"controller.tau", "controller.fc", "plant.L", "plant.R", "plant.m", "disturbance.F_step",
            "controller.mode", "controller.adapt_coil"} <= {k.name for k in fmu_knobs}
    for k in fmu_knobs:
        v = variables[k.name]
        assert k.unit == (v.unit or "")
        if not k.is_choice:
            assert k.high == (float(v.max) if v.max is not None else np.inf)
            assert k.span[0] >= k.low and k.span[1] <= k.high, k.name
    # a knob exists exactly when the FMU declares its variable: leakage appears once the plant has it
    assert ("plant.leakage" in knobs) == ("plant.leakage" in variables)
    spec = next(s for s in K.SPECS if s.name == "plant.leakage")
    fake = {"plant.leakage": SimpleNamespace(type="Real", start="0.1", min="0", max="1", unit="1",
                                             description="leakage share")}
    k = K.knob_of(spec, fake)
    assert (k.low, k.high, k.start, k.span) == (0.0, 1.0, 0.1, (0.0, 1.0))
    assert K.knob_of(spec, {}) is None


def test_what_a_visitor_types_is_parsed_as_a_number_and_checked_never_evaluated(knobs, monkeypatch):
    def refuse(*a, **kw):
        raise AssertionError("evaluated visitor text")
    monkeypatch.setattr(builtins, "eval", refuse)
    monkeypatch.setattr(builtins, "exec", refuse)
    m = knobs["plant.m"]
    for text in ("__import__('os').system('true')", "1+1", "6.7; 1", "nan", "inf", "-inf", "", "  ",
                 "7" * 60, "0x10", "1e400"):
        with pytest.raises(K.FormError):
            K.parse_value(m, text)
    assert K.parse_value(m, " 7.5 ") == 7.5
    with pytest.raises(K.FormError, match=r"out of its range \(> 0 and <= 1000 kg\)"):
        K.parse_value(m, "0")
    with pytest.raises(K.FormError, match="out of its range"):
        K.parse_value(m, "1000.5")
    # display units: mH and mm typed, SI kept
    assert K.parse_value(knobs["plant.L"], "8") == 8e-3
    assert K.parse_value(knobs["controller.z_ref"], "7.5") == 7.5e-3
    # a choice is looked up, not converted
    assert K.parse_value(knobs["controller.mode"], "2") == 2
    for text in ("3", "2.0", "int('2')"):
        with pytest.raises(K.FormError):
            K.parse_value(knobs["controller.mode"], text)
    assert K.parse_value(knobs["scenario.order"], "jacobi") == "jacobi"
    with pytest.raises(K.FormError, match="out of its range"):
        K.parse_value(knobs["scenario.step"], "0")


def test_the_command_line_gives_back_the_overrides(knobs):
    from cosim.__main__ import _parser, parse_set
    from system import scenarios
    form = K.Form(knobs, K.baseline_of(knobs, [scenarios.fig7()]))
    assert form.overrides() == {}
    form.set("plant.m", "7.3")
    form.set("controller.tau", "0.07")
    form.set("controller.mode", "2")
    form.set("scenario.order", "jacobi")
    form.set("disturbance.F_step", "20")          # the experiment's own value: no override
    form.set(K.WEAK_POLE, "3")
    form.set(K.WEAK_STRENGTH, "0.8")
    want = {"plant.m": 7.3, "controller.tau": 0.07, "controller.mode": 2, "scenario.order": "jacobi",
            "plant.pm_scale1": 1.0, "plant.pm_scale2": 1.0, "plant.pm_scale3": 0.8, "plant.pm_scale4": 1.0}
    assert form.overrides() == want
    argv = shlex.split(K.shell_line(K.command_line("fig7", "build/fmus/native", form.overrides())))
    args = _parser().parse_args(argv[3:])
    # a path option resolves against the folder the command is started in (issue 18.4)
    assert (args.command, args.name, args.fmus) == ("run", "fig7", Path("build/fmus/native").resolve())
    assert parse_set(args.overrides) == want


def test_baseline_leaves_what_varies_between_runs_to_the_experiment(knobs):
    from system import scenarios
    base = K.baseline_of(knobs, [scenarios.fig12(2), scenarios.fig12(1)])
    assert base["controller.mode"] is None
    assert base["disturbance.F_amp"] == scenarios.fig12(2).parameters["disturbance.F_amp"]
    assert K.baseline_of(knobs, [scenarios.fig9(True)])["controller.z_ref"] is None   # a stepped command


# -- the runner ------------------------------------------------------------------------------

class CountingLimit:
    """A semaphore of one that remembers how many held it at once."""

    def __init__(self):
        self.lock, self.count, self.most = threading.Lock(), 0, 0
        self.sem = threading.Semaphore(1)

    def __enter__(self):
        self.sem.acquire()
        with self.lock:
            self.count += 1
            self.most = max(self.most, self.count)

    def __exit__(self, *exc):
        with self.lock:
            self.count -= 1
        self.sem.release()


def test_a_flood_of_changes_runs_one_at_a_time_and_the_newest_wins():
    done, limit = [], CountingLimit()
    runners = [Runner(NATIVE, done.append, limit=limit) for _ in range(2)]
    try:
        masses = np.linspace(6.0, 7.4, 15)
        for m in masses:
            for r in runners:
                r.submit(Request("fig7", {"plant.m": float(m)}))
        assert all(r.idle(120.0) for r in runners)
    finally:
        for r in runners:
            r.close()
    assert limit.most == 1                            # never two simulations at once, across pages
    assert all(r.max_running == 1 for r in runners)
    assert all(r.runs_started < len(masses) for r in runners)   # waiting requests replaced, not queued
    # each page gets the result of its newest request only
    assert len(done) == 2 and all(d.request.overrides == {"plant.m": float(masses[-1])} for d in done)
    assert all(d.results[0].scenario.parameters["plant.m"] == float(masses[-1]) for d in done)


def test_the_next_change_cancels_a_long_run():
    done, progress = [], []
    r = Runner(NATIVE, done.append, progress.append)
    try:
        # 600 s simulated: long enough to be cancelled even on the C runner (fig21's own 9 s take
        # it about 30 ms on an idle machine)
        r.submit(Request("fig21", {"scenario.stop_time": 600.0}))
        assert _wait(lambda: progress)
        r.submit(Request("fig7"))
        assert r.idle(120.0)
    finally:
        r.close()
    assert [d.request.name for d in done] == ["fig7"]
    assert len(r.cancelled) == 1 and r.cancelled[0][0] == "fig21" and r.cancelled[0][1] < 600.0
    assert "fig21: run 1 (fig21) at t = " in progress[0]


def test_a_run_past_its_wall_time_limit_stops_with_a_message():
    done = []
    r = Runner(NATIVE, done.append)
    r.run_limit = 0.05
    try:
        r.submit(Request("fig21", {"scenario.stop_time": 600.0}))     # past 0.05 s even on the C runner
        assert r.idle(60.0)
    finally:
        r.close()
    assert len(done) == 1 and done[0].kind == "error" and "wall time" in done[0].message


def _wait(predicate, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return False


# -- the page ----------------------------------------------------------------------------------

@pytest.fixture
def page(tmp_path, knobs):
    from bokeh.document import Document

    from cosim.app.page import AppConfig, Page
    cfg = AppConfig(NATIVE, tmp_path / "saved", "fig7", threading.Semaphore(1), knobs)
    p = Page(Document(), cfg, schedule=lambda fn: fn())
    assert p.runner.idle(120.0)
    yield p
    p.runner.close()


def _status(p):
    return p.status.text


def test_bad_input_shows_its_message_and_keeps_the_last_good_result(page):
    good, data = page.good, page.source.data
    assert "4 of 4 claims" in page.claims.text and good is not None
    claims = page.claims.text
    # a field out of its range: refused on the page, nothing run
    page.fields["plant.m"].value = "5000"
    assert "out of its range" in _status(page) and "last good result" in _status(page)
    assert page.fields["plant.m"].value == "6.7" and "plant.m" not in page.form.values
    page.fields["controller.tau"].value = "os.system('true')"
    assert "is not a number" in _status(page)
    assert page.runner.runs_started == 1
    # a step the controller does not serve: refused by the master's check, before anything runs
    page.fields["scenario.step"].value = "50"        # ms
    assert page.runner.idle(60.0)
    assert "refused" in _status(page) and "not served by the controller" in _status(page)
    # the knobs are back where the shown result was made
    assert "scenario.step" not in page.form.values and page.fields["scenario.step"].value == "1"
    # an FMU error (z_min above z_max: the controller refuses to start)
    page.runner.submit(Request("fig7", {"controller.z_min": 0.0105}))
    assert page.runner.idle(60.0)
    assert "FMU error" in _status(page) and "z_max" in _status(page)
    assert page.good is good and page.source.data is data and page.claims.text == claims


def test_a_change_redraws_and_the_claims_follow(page):
    gap0 = np.array(page.source.data["gap1"])
    page.widgets["plant.m"].value = 7.5
    assert page.runner.idle(60.0)
    assert page.good.request.overrides == {"plant.m": 7.5}
    assert page.fields["plant.m"].value == "7.5"
    gap1 = np.array(page.source.data["gap1"])
    # a heavier magnet under zero-power control settles where its magnets alone carry it: lower
    assert gap1[:500].mean() < gap0[:500].mean() - 1e-2
    assert "FAIL" in page.claims.text            # "levitates at about 5.5 mm" no longer holds
    assert page.command.text.endswith("--set plant.m=7.5")


@pytest.mark.slow
def test_the_saved_command_line_gives_the_same_run(page, monkeypatch):
    from cosim.__main__ import main
    page.fields["plant.R"].value = "0.7"
    assert page.runner.idle(60.0)
    page._on_save()
    saved = next(page.config.out_dir.glob("fig7-*"))
    line = (saved / "command.sh").read_text().splitlines()[-1]
    argv = shlex.split(line)
    assert argv[:5] == ["python", "-m", "cosim", "run", "fig7"] and "plant.R=0.7" in argv
    monkeypatch.chdir(ROOT)                       # the command line's paths are relative to the repository
    status = main(argv[3:] + ["--quiet"])
    assert status in (0, 3)
    out = Path(argv[argv.index("--out") + 1])
    out = out if out.is_absolute() else ROOT / out
    assert (out / "fig7.csv").read_bytes() == (saved / "fig7.csv").read_bytes()


# -- the server -------------------------------------------------------------------------------

def test_it_listens_on_loopback_unless_told_and_warns_when_told(monkeypatch, capsys):
    from cosim.__main__ import _parser
    from cosim.app import server as S
    assert _parser().parse_args(["app"]).host == "127.0.0.1"
    assert S.host_warning("127.0.0.1") is None and S.host_warning("localhost") is None
    assert S.host_warning("::1") is None
    warning = S.host_warning("0.0.0.0")
    assert "WARNING" in warning and "anyone" in warning and "simulations" in warning
    assert S.origin_hosts("127.0.0.1") == ["127.0.0.1", "localhost"]
    srv = S.make_server(NATIVE, port=0)
    try:
        addresses = {s.getsockname()[0] for s in srv._http._sockets.values()}
        assert addresses == {"127.0.0.1"}
    finally:
        srv.stop()
    # told another address, it warns before it listens (here the listening is refused)
    def no_listen(*a, **kw):
        raise OSError("not listening in a test")
    monkeypatch.setattr(S, "make_server", no_listen)
    args = _parser().parse_args(["app", "--host", "0.0.0.0", "--fmus", str(NATIVE)])
    assert S.main(args) == 2
    assert warning in capsys.readouterr().err


@pytest.mark.slow
def test_another_experiment_brings_its_runs_and_a_bode_figure_its_view(page):
    from cosim.paper.bode import TOL_DB
    page.experiment.value = "fig12"
    assert page.runner.idle(120.0)
    assert page.good.request.name == "fig12" and "3 of 3" in page.claims.text
    assert page.run_pick.visible and page.run_pick.labels == ["fig12_mode2", "fig12_mode1"]
    assert page.form.baseline["controller.mode"] is None       # the two runs differ in it
    assert page.widgets["controller.mode"].value == ""
    first = page.source.data
    page.run_pick.active = 1
    assert page.source.data is not first
    assert page.source.data["e1"] is page.series["fig12_mode1"]["e1"]
    page.experiment.value = "fig13"
    assert page.runner.idle(300.0)
    assert page.bode.visible and not page.plots.visible
    pts, cur = page.bode_points.data, page.bode_curves.data
    assert len(pts["f"]) == 16 and "7 of 7" in page.claims.text
    # each co-simulated point lies on its mode's curve, within the figure's tolerance
    for mode, f, g, c in zip(pts["mode"], pts["f"], pts["gap_dB"], pts["current_dB"]):
        for value, col in ((g, f"{mode}_gap_dB_re_1m_per_N"), (c, f"{mode}_current_dB_re_1A_per_N")):
            on_curve = np.interp(np.log(f), np.log(cur["f"]), cur[col])
            assert abs(value - on_curve) < TOL_DB, (mode, f, col)


def test_a_server_opens_at_most_its_pages(knobs, tmp_path):
    from bokeh.document import Document

    from cosim.app.page import AppConfig, PageLimit, make_page
    cfg = AppConfig(NATIVE, tmp_path, "fig7", threading.Semaphore(1), knobs)
    pages = PageLimit(1)
    first = make_page(Document(), cfg, pages)
    try:
        full = Document()
        assert make_page(full, cfg, pages) is None
        assert "open 1 times already" in full.get_model_by_name("full").text
    finally:
        first.runner.idle(60.0)
        first.runner.close()
    pages.give()                      # the first page's session ended
    assert pages.take()
