// Opens the web view of a finished mission in headless Chromium for station/tests/web.rs and
// says what its verdict reads, as one JSON line: node verdict.mjs URL SCREENSHOT.png
import { launch, open } from "./launch.mjs";

const [url, shot] = process.argv.slice(2);
const browser = await launch();
const errors = [];
try {
  const page = await open(browser, url, errors);
  await page.waitForFunction(() => !document.getElementById("verdict").hidden, null, { timeout: 20000 });
  const verdict = await page.evaluate(() => {
    const v = document.getElementById("verdict");
    return { text: v.textContent, class: v.className, badges: [...document.querySelectorAll("[id^=up-]")].map((b) => b.textContent) };
  });
  await page.screenshot({ path: shot, fullPage: true });
  console.log(JSON.stringify({ ...verdict, errors }));
} catch (e) {
  console.log(JSON.stringify({ failed: String(e), errors }));
  process.exitCode = 1;
} finally {
  await browser.close();
}
