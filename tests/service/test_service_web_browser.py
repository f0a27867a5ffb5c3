"""The web page in a real headless Chromium (Selenium) against a real ``ident serve`` with a key.

The page loads without console errors, takes the key, picks planar3 and the bundled example
``planar3_excitation.csv``, streams it and shows the final estimate, runs a batch estimate and
shows its table and figures, and saves the estimate JSON and the feedforward table.

"The same estimate" for the stream: the websocket's final estimate of the default method
(``wls``, the accumulated batch estimate in constant memory) over the rows the page sent, in the
frames it sent them. Two streams:

- frames of 100 rows (the live charts): equal to :class:`ident.identification.StreamIdentifier`
  run here on the same rows in the same frames with the same configuration (``dt`` the log's,
  as the page sends it), values and std to 1e-12; the values equal the CLI's (``ident identify
  LOG --robot planar3``) to 1e-12 too, the std not (the residual variance is summed frame by
  frame: 3e-6 relative);
- one frame of the whole log (the batch reader's 4096-row blocks, as ``tests/test_contract.py``
  ``test_same_estimate_everywhere`` sends it): values and std equal the CLI's to 1e-12.

Needs Chromium and its driver (Debian: ``apt-get install chromium chromium-driver``); without
them the test skips, but with ``IDENT_REQUIRE_BROWSER=1`` (as ``.ci/run`` sets) it fails.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from ident.identification import StreamIdentifier
from ident.identification.words import DEFAULT_METHOD, DEFAULT_MODEL
from ident.ingest import read_log
from ident.robot import datasets_dir, planar3
from tests.service.conftest import API_KEY

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
EXAMPLE = "planar3_excitation.csv"
LOG = datasets_dir() / "logs" / EXAMPLE
KEY = {"X-API-Key": API_KEY}
WAIT_S = 60.0


def _browser_paths() -> tuple[Path, Path]:
    """Chromium and chromedriver, or a skip (a failure with ``IDENT_REQUIRE_BROWSER=1``)."""
    chromium = Path(shutil.which("chromium") or CHROMIUM)
    driver = Path(shutil.which("chromedriver") or CHROMEDRIVER)
    missing = [str(p) for p in (chromium, driver) if not p.is_file()]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("the selenium package (pip install 'ident[dev]')")
    if missing:
        reason = (
            f"the browser test needs {', '.join(missing)}: apt-get install chromium chromium-driver"
        )
        if os.environ.get("IDENT_REQUIRE_BROWSER") == "1":
            pytest.fail(f"IDENT_REQUIRE_BROWSER=1 but {reason}")
        pytest.skip(reason)
    return chromium, driver


@pytest.mark.parametrize("required", [False, True])
def test_without_a_browser_the_test_skips_unless_required(monkeypatch, tmp_path, required):
    import tests.service.test_service_web_browser as module

    monkeypatch.setattr(module.shutil, "which", lambda name: None)
    monkeypatch.setattr(module, "CHROMIUM", tmp_path / "chromium")
    monkeypatch.setattr(module, "CHROMEDRIVER", tmp_path / "chromedriver")
    if required:
        monkeypatch.setenv("IDENT_REQUIRE_BROWSER", "1")
    else:
        monkeypatch.delenv("IDENT_REQUIRE_BROWSER", raising=False)
    outcome = pytest.fail.Exception if required else pytest.skip.Exception
    with pytest.raises(outcome, match="apt-get install chromium chromium-driver"):
        module._browser_paths()


@pytest.fixture
def browser(tmp_path):
    chromium, driver_path = _browser_paths()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    downloads = tmp_path / "downloads"
    downloads.mkdir()
    options = webdriver.ChromeOptions()
    options.binary_location = str(chromium)
    for arg in (
        "--headless=new",
        "--no-sandbox",  # root in a container
        "--disable-dev-shm-usage",
        "--disable-gpu",
        "--window-size=1280,1500",
        "--no-first-run",
        "--disable-extensions",
    ):
        options.add_argument(arg)
    options.add_experimental_option(
        "prefs",
        {"download.default_directory": str(downloads), "download.prompt_for_download": False},
    )
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(
        service=Service(executable_path=str(driver_path), log_output=str(tmp_path / "driver.log")),
        options=options,
    )
    driver.execute_cdp_cmd(
        "Browser.setDownloadBehavior", {"behavior": "allow", "downloadPath": str(downloads)}
    )
    driver.downloads = downloads
    driver.console = []  # every browser log entry, read as the test goes
    try:
        yield driver
    finally:
        driver.quit()


def console(driver) -> list[dict]:
    driver.console.extend(driver.get_log("browser"))
    return driver.console


def no_console_errors(driver) -> None:
    severe = [e for e in console(driver) if e["level"] == "SEVERE"]
    assert not severe, f"the page logged errors: {severe}"


def wait_for(driver, condition, what: str, timeout: float = WAIT_S):
    """``condition(driver)`` once truthy; fails naming ``what`` and the page's message."""
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.support.ui import WebDriverWait

    try:
        return WebDriverWait(driver, timeout, poll_frequency=0.05).until(condition)
    except TimeoutException:
        message = driver.find_element("id", "message").text
        raise AssertionError(
            f"{what}: not after {timeout} s; the page says {message!r}; "
            f"console {console(driver)[-5:]}"
        ) from None


def by_id(driver, element_id: str):
    return driver.find_element("id", element_id)


def set_value(driver, element_id: str, value) -> None:
    field = by_id(driver, element_id)
    field.clear()
    field.send_keys(str(value))


def table_numbers(driver, table_id: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names, values and std of an estimate table, from the cells' exact numbers."""
    rows = driver.find_elements("css selector", f"#{table_id} tbody tr")
    names, values, std = [], [], []
    for row in rows:
        cells = row.find_elements("tag name", "td")
        names.append(cells[0].text)
        values.append(float(cells[2].get_attribute("data-value")))
        std.append(float(cells[3].get_attribute("data-value")))
    return names, np.array(values), np.array(std)


def stream(driver, rows: int, pace_ms: int, screenshot: Path | None = None):
    """Stream the chosen log in frames of ``rows``; the final estimate's table."""
    set_value(driver, "batch-rows", rows)
    set_value(driver, "report-every", rows)
    set_value(driver, "pace", pace_ms)
    by_id(driver, "stream-start").click()
    status = by_id(driver, "stream-status")
    if screenshot is not None:
        wait_for(
            driver,
            lambda d: int(by_id(d, "stream-progress").get_attribute("data-sent") or 0) >= 2000,
            "two thirds of the log streamed",
        )
        driver.execute_script("document.getElementById('stream-section').scrollIntoView()")
        driver.save_screenshot(str(screenshot))
    state = wait_for(
        driver,
        lambda d: (
            status.get_attribute("data-state") in ("done", "failed")
            and status.get_attribute("data-state")
        ),
        "the stream's final estimate",
    )
    assert state == "done", status.text
    assert "final estimate after 3001 of 3001 samples" in status.text
    return table_numbers(driver, "stream-table")


def in_process(batch_rows: int):
    """The websocket's numbers computed here: the same rows, frames and configuration."""
    robot = planar3()
    log = read_log(LOG, robot=robot)
    identifier = StreamIdentifier(robot, method=DEFAULT_METHOD, model=DEFAULT_MODEL, dt=log.dt)
    for start in range(0, log.n_samples, batch_rows):
        part = slice(start, start + batch_rows)
        identifier.feed(log.t[part], log.q[part], log.dq[part], log.wrench[part])
    report = identifier.report()
    return list(identifier.names), report.values, report.std


def cli_estimate(tmp_path: Path) -> dict:
    from typer.testing import CliRunner

    from ident.cli import app

    out = tmp_path / "cli.json"
    args = ["identify", str(LOG), "--robot", "planar3", "--out", str(out), "--quiet"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return json.loads(out.read_text())


def downloaded(driver, name: str) -> Path:
    path = driver.downloads / name
    wait_for(driver, lambda d: path.is_file() and path.stat().st_size > 0, f"the download {name}")
    return path


def test_the_page_streams_and_estimates_as_the_cli(live_server_factory, browser, tmp_path):
    started = time.monotonic()
    server = live_server_factory(IDENT_API_KEY=API_KEY).start()
    driver = browser
    driver.get(f"{server.url}/")
    # the key, asked for before anything else
    key_field = wait_for(
        driver,
        lambda d: by_id(d, "api-key").is_displayed() and by_id(d, "api-key"),
        "the key field",
    )
    no_console_errors(driver)
    assert "API key" in by_id(driver, "message").text
    key_field.send_keys(API_KEY)
    by_id(driver, "key-save").click()
    wait_for(
        driver,
        lambda d: "disabled" not in by_id(d, "main").get_attribute("class"),
        "the page enabled",
    )
    assert driver.execute_script("return sessionStorage.getItem('ident.apiKey')") == API_KEY
    assert not by_id(driver, "key-form").is_displayed()

    from selenium.webdriver.support.ui import Select

    robot = Select(by_id(driver, "robot"))
    assert {"planar3", "panda"} <= {o.get_attribute("value") for o in robot.options}
    robot.select_by_value("planar3")
    assert (
        Select(by_id(driver, "model")).first_selected_option.get_attribute("value") == DEFAULT_MODEL
    )
    method = Select(by_id(driver, "method"))
    assert method.first_selected_option.get_attribute("value") == DEFAULT_METHOD
    assert {o.get_attribute("value") for o in method.options} >= {"ols", "wls", "rls", "kalman"}
    Select(by_id(driver, "example")).select_by_value(EXAMPLE)
    by_id(driver, "example-use").click()
    log_select = by_id(driver, "log")
    wait_for(
        driver,
        lambda d: Select(log_select).first_selected_option.text.startswith(EXAMPLE),
        "the example uploaded and picked",
    )
    log_id = Select(log_select).first_selected_option.get_attribute("value")
    stored = httpx.get(f"{server.url}/logs/{log_id}", headers=KEY).json()
    assert stored["filename"] == EXAMPLE and stored["sha256"]

    # the stream, in frames of 100 rows: the live charts, then the final estimate
    shot = tmp_path / "web-page.png"
    names, values, std = stream(driver, rows=100, pace_ms=40, screenshot=shot)
    assert shot.stat().st_size > 10_000
    charts = driver.find_elements("css selector", "#charts canvas.chart")
    assert [c.get_attribute("data-name") for c in charts] == names
    expected_names, expected_values, expected_std = in_process(100)
    assert names == expected_names
    np.testing.assert_allclose(values, expected_values, rtol=1e-12, atol=0)
    np.testing.assert_allclose(std, expected_std, rtol=1e-12, atol=0)
    cli = cli_estimate(tmp_path)
    assert cli["method"] == DEFAULT_METHOD and cli["names"] == names
    np.testing.assert_allclose(values, cli["values"], rtol=1e-12, atol=0)

    # the whole log in one frame: the CLI's numbers, std included
    names, values, std = stream(driver, rows=4096, pace_ms=0)
    np.testing.assert_allclose(values, cli["values"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(std, cli["std"], rtol=1e-12, atol=0)

    # a batch estimate: the job's table and figures
    by_id(driver, "batch-run").click()
    batch = by_id(driver, "batch-status")
    status = wait_for(driver, lambda d: batch.get_attribute("data-status"), "the batch job")
    assert status == "done", batch.text
    job = httpx.get(f"{server.url}/estimates/{batch.get_attribute('data-job')}", headers=KEY).json()
    assert job["status"] == "done" and job["request"]["log_ids"] == [log_id]
    assert job["request"]["method"] == DEFAULT_METHOD and job["request"]["robot"] == "planar3"
    names, values, std = table_numbers(driver, "estimate-table")
    assert names == job["estimate"]["names"]
    np.testing.assert_array_equal(values, job["estimate"]["values"])
    np.testing.assert_array_equal(std, job["estimate"]["std"])
    expressions = [
        row.find_elements("tag name", "td")[1].text
        for row in driver.find_elements("css selector", "#estimate-table tbody tr")
    ]
    assert expressions == job["estimate"]["expressions"]
    np.testing.assert_allclose(values, cli["values"], rtol=1e-12, atol=0)
    assert job["figures"], job
    wait_for(
        driver,
        lambda d: d.execute_script(
            "const imgs = [...document.querySelectorAll('#figures img')];"
            "return imgs.length === arguments[0]"
            " && imgs.every(i => i.complete && i.naturalWidth > 0);",
            len(job["figures"]),
        ),
        "the report figures shown",
    )
    alts = [i.get_attribute("alt") for i in driver.find_elements("css selector", "#figures img")]
    assert alts == job["figures"]

    # the downloads: the estimate JSON and the feedforward table, as the API answers them
    by_id(driver, "download-estimate").click()
    saved = json.loads(downloaded(driver, f"{job['id']}.json").read_text())
    assert saved == job["estimate"]
    by_id(driver, "download-feedforward").click()
    table = downloaded(driver, f"{job['id']}-feedforward.csv").read_text()
    answer = httpx.post(
        f"{server.url}/estimates/{job['id']}/feedforward",
        json={"trajectory": "paper", "rate": 100, "format": "csv"},
        headers=KEY,
    )
    assert answer.status_code == 200 and table == answer.text
    rows = by_id(driver, "download-status").get_attribute("data-rows")
    assert int(rows) == len(answer.text.strip().splitlines()) - 1 > 100

    no_console_errors(driver)
    assert time.monotonic() - started < 120, "the browser test must stay quick"
