"""Real-browser tests of the explorer's three-link and five-link models (issue #16): Playwright driving Debian's
Chromium, with the server, browser and page helpers of :mod:`test_app_browser` (a server of this module's own).

Screenshots are saved under ``test-artifacts/app/`` (gitignored)."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

from test_app_browser import (  # noqa: E402,F401  (tests/ is on sys.path: rootdir conftest; fixtures by name)
    _close_pages,
    _open,
    _set_number,
    _shot,
    _wait_for,
    app,
    browser,
)


@pytest.mark.parametrize("model", ["three-link", "five-link"])
def test_each_n_dof_model_walks_with_its_plots_a_comparison_a_job_and_its_derivation(
        browser, app, model):  # noqa: F811  (the fixtures imported above)
    """Model three-link and five-link (issue #16), chosen in the page: the SCOT gait walking closed loop, the biped
    drawn from the model's points (stance leg, swing leg, torso; knees for the five-link) and framed, the coupling
    plot with one curve per term, a second gait compared (a second biped, the phase portrait with the limit cycles'
    Floquet multipliers, or the fall and its reason), a plant change, rough ground (drawn, named, a fall's step
    and landing height), a RoA job (and, for the three-link, an optimise job)
    with its progress, and the derivation panel with the values at the cursor."""
    page = _open(browser, app)
    ui = app.clients[max(app.clients)]
    mode = ui.models
    segments, terms = {"three-link": (3, 2), "five-link": (5, 4)}[model]
    page.locator("input.mantine-Select-input:visible").first.click()  # the Walk tab's first choice: Model
    page.get_by_role("option", name=model, exact=True).click()
    page.get_by_text(re.compile(rf"{model} scot-[0-9.]+: ")).first.wait_for(timeout=60_000)
    assert mode.warmup.ready.wait(900), mode.warmup.preparing()
    page.get_by_text("source: the closed-loop walk").first.wait_for(timeout=120_000)
    page.wait_for_function("window.__viserSceneTree.getState()['/model/links'] !== undefined", timeout=20_000)
    n = page.evaluate("window.__viserSceneTree.getState()['/model/links'].message.props.points.length")
    assert n in (segments * 2 * 3 * 4, segments * 2 * 3), n  # the segments (bytes of float32, or numbers)
    # the coupling plot: t, one curve per term, their sum, the two envelope series of its scale, the cursor
    page.wait_for_function(f"""() => Object.values(window.__viserTestpoints.uplots).map(tp => tp.chart)
        .some(c => c.root.offsetParent !== null && c.root.querySelector('.u-title').textContent
              .startsWith('coupling c =') && c.series.length === {terms + 5})""", timeout=20_000)
    assert not page.get_by_text("Phase portrait (q2, dq2)").first.is_visible()  # the two-link's views stand aside
    page.get_by_text(f"Phase portrait of {model}").first.wait_for(timeout=20_000)
    def framed(lanes: int) -> bool:  # the page's camera looks where the framing of the model and its lanes says
        from explorer.app.scene import camera_view

        cam = ui.client.camera
        look_at, position = camera_view(mode.stage.height(), mode.stage.lanes, cam.fov, cam.aspect,
                                        span=mode.stage.span())
        return mode._framed == (model, lanes) and np.allclose(cam.look_at, look_at, atol=0.05) \
            and np.allclose(cam.position, position, atol=0.05)

    _wait_for(lambda: framed(1))  # the camera framed the model (its height, one lane)
    other = next(g for g in mode.names(model) if g.startswith("max-coupling"))
    mode.compare.value = other
    _wait_for(lambda: framed(2))  # and both lanes
    page.get_by_text(re.compile(r"^B: ")).first.wait_for(timeout=60_000)
    page.wait_for_function("window.__viserSceneTree.getState()['/model/links_b'] !== undefined", timeout=20_000)
    if mode.other.fell:  # the five-link's max-coupling gait falls in closed loop: the status says where and why
        page.get_by_text(f"FELL in step {mode.other.steps_completed + 1}").first.wait_for(timeout=20_000)
        page.get_by_text("no limit cycle").first.wait_for(timeout=60_000)
    else:
        page.wait_for_function("document.body.innerText.split('Floquet multipliers').length === 3", timeout=60_000)
    page.get_by_role("button", name="Pause").click()
    page.wait_for_timeout(1500)
    _shot(page, f"15-{model}-compared")
    mode.compare.value = "(none)"
    page.get_by_role("tab", name="Model").click()
    page.get_by_text(f"{model}: plant parameters").wait_for(timeout=10_000)
    box = page.locator("*:text-is('mT (kg)'):visible").first.locator("xpath=ancestor::div[3]")  # this model's
    box.locator("input.mantine-NumberInput-input").first.fill("15")
    box.locator("input.mantine-NumberInput-input").first.press("Enter")
    _wait_for(lambda: mode.options().plant["mT"] == 15.0)
    page.wait_for_timeout(1500)
    _shot(page, f"16-{model}-plant-sliders")
    page.get_by_role("tab", name="Walk").click()
    page.get_by_text(re.compile(r"model mismatch: the plant's mT .* → 15 kg")).first.wait_for(timeout=30_000)
    _shot(page, f"16-{model}-plant")
    page.get_by_role("tab", name="Model").click()
    page.locator("button:visible", has_text="Plant = the gait's model").click()  # back to the gait's own model
    page.get_by_role("tab", name="Walk").click()
    page.get_by_text("plant = the gait's model (no mismatch)").first.wait_for(timeout=30_000)
    # rough ground (the Model tab's terrain, the two-link's seeded step heights): drawn, named in the status
    page.get_by_role("tab", name="Model").click()
    _set_number(page, "Terrain sigma (cm)", 0.5)
    page.get_by_role("tab", name="Walk").click()
    page.get_by_text("ground: rough, step heights from N(0, 0.5 cm), seed 0").first.wait_for(timeout=30_000)
    page.wait_for_function("window.__viserSceneTree.getState()['/model/ground/step1'] !== undefined", timeout=20_000)
    if mode.traj.fell:  # the five-link's SCOT gait: in which step, why, and that step's landing height
        page.get_by_text(re.compile(rf"FELL in step {mode.traj.steps_completed + 1}.*landing point")).first.wait_for(
            timeout=20_000)
    page.wait_for_timeout(1500)
    _shot(page, f"16-{model}-rough")
    page.get_by_role("tab", name="Model").click()
    _set_number(page, "Terrain sigma (cm)", 0)
    page.get_by_role("tab", name="Walk").click()
    page.get_by_text("ground: level").first.wait_for(timeout=30_000)
    page.get_by_role("tab", name="Optimise / RoA").click()
    _set_number(page, "RoA offsets", 1)
    page.get_by_role("button", name="Estimate RoA").click()
    # the plant is the gait's model: the zero dynamics answer in milliseconds, so the job's progress line may be
    # gone before the page is looked at; the result says how it was found
    page.get_by_text(re.compile(r"RoA: (the closed-loop limit cycle|the zero dynamics)|tightest bound")).first.wait_for(
        timeout=60_000)
    page.get_by_text("tightest bound").first.wait_for(timeout=300_000)
    assert page.get_by_text(f"RoA of {model} scot").count() >= 1
    _shot(page, f"17-{model}-roa")
    if model == "three-link":
        _set_number(page, "Speed (m/s)", 0.7)
        page.get_by_role("button", name="Optimise").click()
        page.get_by_text(re.compile(r"optimise: three-link: scot at 0.7 m/s")).first.wait_for(timeout=30_000)
        page.get_by_text("optimised gait three-link scot-0.70 (optimised) added").first.wait_for(timeout=300_000)
        page.get_by_role("tab", name="Walk").click()
        page.get_by_text("three-link scot-0.70 (optimised): ").first.wait_for(timeout=60_000)
        _shot(page, f"18-{model}-optimised")
    page.get_by_role("tab", name="Derivation").click()
    page.wait_for_function("Array.from(document.querySelectorAll('.ce-val')).some(v => v.textContent"
                           ".startsWith('s = '))", timeout=300_000)
    page.wait_for_timeout(800)
    _shot(page, f"19-{model}-derivation")
    mode.choice.value = "two-link"
    page.close()
