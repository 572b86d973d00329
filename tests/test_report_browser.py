"""report.html in a real browser: Debian's Chromium, headless, driven by selenium (ChromeDriver).

A short campaign writes its report; Chromium opens it from disk, and the test checks that every
figure loaded (decoded, with a size), that nothing was asked of the network (every request the
browser made, from its performance log, is a file of the run folder), that the figures-of-merit
table sets ours beside the paper's and names the protocol, and saves a screenshot of the whole
page (``--screenshot-dir``, default the test's tmp folder; the README's picture is one).
Chromium and ChromeDriver are installed by tools/setup_browser.sh (``make test`` runs it).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

from cell_bringup.testing import CellCommand

CHROMIUM = '/usr/bin/chromium'
CHROMEDRIVER = '/usr/bin/chromedriver'


def browser() -> webdriver.Chrome:
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage',
                     '--window-size=1280,900', '--hide-scrollbars', '--no-first-run', '--disable-extensions',
                     '--disable-background-networking', '--disable-component-update', '--disable-sync'):
        options.add_argument(argument)
    options.set_capability('goog:loggingPrefs', {'performance': 'ALL'})
    return webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))


@pytest.mark.timeout(600)
def test_the_report_renders_in_chromium_with_every_figure_and_no_network(
        ros_domain: int, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    assert shutil.which('chromium') and shutil.which('chromedriver'), 'run tools/setup_browser.sh (make test does)'
    run_dir = tmp_path / 'run'
    command = CellCommand('run', '--panels', '1', '--holes', '14', '--initial-dataset-size', '10', '--no-images',
                          '--no-raw-signals', '--campaign-id', 'browser', '-o', str(run_dir), '--timeout', '400')
    try:
        code, out = command.finish(timeout_s=500)
    finally:
        command.close()
    assert code == 0, out[-4000:]
    report = run_dir / 'report.html'

    driver = browser()
    try:
        driver.get(report.as_uri())
        driver.execute_script('return document.readyState')
        images = driver.execute_script(
            'return Array.from(document.images).map(i => [i.getAttribute("src"), i.complete, i.naturalWidth])')
        assert len(images) >= 6, images
        for src, complete, width in images:
            assert complete and width > 0, f'{src} did not load'
            assert (run_dir / src).is_file()
        requests = [json.loads(entry['message'])['message'] for entry in driver.get_log('performance')]
        urls = {m['params']['request']['url'] for m in requests if m['method'] == 'Network.requestWillBeSent'}
        assert report.as_uri() in urls
        assert all(url.startswith(run_dir.as_uri()) or url.startswith('data:') for url in urls), \
            f'asked of the network or outside the run: {sorted(u for u in urls if not u.startswith("file:"))}'
        text = driver.find_element('tag name', 'body').text
        assert 'Figures of merit' in text and 'protocol' in text and 'paper' in text
        tables = driver.execute_script('return Array.from(document.querySelectorAll("table")).map('
                                       't => Array.from(t.rows).map(r => Array.from(r.cells).map(c => c.textContent)))')
        parameters, merit = tables[0], tables[1]
        assert parameters[0] == ['parameter', 'ours', "the paper's"]
        assert ['theta1_mm', '0.06', '0.06'] in parameters and ['protocol', 'paper', 'paper'] in parameters
        assert merit[0] == ['', 'ours', 'paper'] and merit[1][0] == 'protocol' and len(merit) > 20
        height = driver.execute_script('return document.documentElement.scrollHeight')
        driver.set_window_size(1280, min(int(height) + 40, 12000))
        target = Path(str(request.config.getoption('--screenshot-dir') or tmp_path)) / 'report.png'
        target.parent.mkdir(parents=True, exist_ok=True)
        assert driver.save_screenshot(str(target))
        assert target.stat().st_size > 20_000
    finally:
        driver.quit()
