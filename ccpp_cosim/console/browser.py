"""A headless Chromium on the panel, for the tests, the latency bench and the screenshot.

Bokeh draws each widget inside a shadow root, so elements are found by a search that walks
them (:meth:`HeadlessPanel.find`, by the Bokeh model's ``name``, which the panel gives every
control and display). Needs Debian's ``chromium`` and ``chromium-driver`` and selenium.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from typing import Any

# Finds the element of the Bokeh model named arguments[0] (the panel gives it the class
# ccpp-<name>), or the first element matching the CSS selector arguments[1] inside it, walking
# every shadow root.
_FIND_JS = """
const [name, inner] = arguments
function search(root) {
  const hit = root.querySelector('.ccpp-' + name)
  if (hit) return hit
  for (const el of root.querySelectorAll('*')) {
    if (el.shadowRoot) {
      const found = search(el.shadowRoot)
      if (found) return found
    }
  }
  return null
}
const el = search(document)
if (!el || !inner) return el
return (el.shadowRoot && el.shadowRoot.querySelector(inner)) || el.querySelector(inner)
"""

_VALUE_JS = """
const model = Bokeh.documents[0].get_model_by_name(arguments[0])
return model ? model[arguments[1]] : null
"""

# What the Div named arguments[0] shows (the page writes the changing texts into it directly).
_SHOWN_JS = """
const model = Bokeh.documents[0].get_model_by_name(arguments[0])
const view = model ? Bokeh.index.find_one(model) : null
return view && view.markup_el ? view.markup_el.textContent : null
"""


def chromium_available() -> str | None:
    """None if a headless Chromium and its driver are here, else what is missing."""
    missing = [name for name in ("chromium", "chromedriver") if shutil.which(name) is None]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium (pip install -e '.[console]')")
    return ", ".join(missing) or None


class HeadlessPanel:
    """One headless Chromium window on the console's page."""

    def __init__(self, url: str, width: int = 1500, height: int = 1150) -> None:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self._profile = tempfile.mkdtemp(prefix="ccpp-console-chromium-")
        options = webdriver.ChromeOptions()
        options.binary_location = shutil.which("chromium") or "chromium"
        for flag in ("--headless=new", "--no-sandbox", "--disable-gpu",
                     "--disable-dev-shm-usage", f"--window-size={width},{height}",
                     "--disable-background-timer-throttling",
                     "--disable-renderer-backgrounding", f"--user-data-dir={self._profile}",
                     f"--crash-dumps-dir={self._profile}"):
            options.add_argument(flag)
        self.driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")),
                                       options=options)
        self.driver.set_script_timeout(60)
        self.driver.get(url)
        self.wait_for(lambda: self.find("status") is not None, 30, "the panel to load")

    def wait_for(self, condition: Any, timeout: float, what: str) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                value = condition()
            except Exception:  # noqa: BLE001 - the page is still loading
                value = None
            if value:
                return value
            time.sleep(0.05)
        raise TimeoutError(f"waited {timeout:g} s for {what}")

    def find(self, name: str, inner: str | None = None) -> Any:
        return self.driver.execute_script(_FIND_JS, name, inner)

    def value(self, name: str, prop: str) -> Any:
        return self.driver.execute_script(_VALUE_JS, name, prop)

    def click(self, name: str) -> None:
        """Click the button (or toggle, or first radio button) of model ``name``."""
        self.find(name, "button").click()

    def click_label(self, name: str, label: str) -> None:
        """Click the button labelled ``label`` of a radio button group."""
        group = self.find(name)
        for button in group.shadow_root.find_elements("css selector", "button"):
            if button.text.strip() == label:
                button.click()
                return
        raise LookupError(f"{name} has no button {label!r}")

    def type_into(self, name: str, text: str) -> None:
        """Replace the text of a spinner or text input and commit it (Enter)."""
        from selenium.webdriver.common.keys import Keys

        field = self.find(name, "input")
        field.click()
        old = field.get_attribute("value") or ""
        field.send_keys(Keys.END + Keys.BACKSPACE * (len(old) + 2) + text + Keys.ENTER)

    def text(self, name: str) -> str:
        """The text the page shows in the display (a Div) ``name``."""
        return self.driver.execute_script(_SHOWN_JS, name) or ""

    def key(self, key: str) -> None:
        from selenium.webdriver.common.action_chains import ActionChains

        ActionChains(self.driver).send_keys(key).perform()

    def screenshot(self, path: str) -> None:
        self.driver.save_screenshot(path)

    def close(self) -> None:
        try:
            self.driver.quit()
        except Exception:  # noqa: BLE001 - the browser may be gone already
            pass
        shutil.rmtree(self._profile, ignore_errors=True)
