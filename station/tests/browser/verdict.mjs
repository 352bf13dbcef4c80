// Opens the web view of a finished mission in headless Chromium for station/tests/web.rs and
// says what its verdict reads, as one JSON line: node verdict.mjs URL SCREENSHOT.png
import { chromium } from "playwright-core";

const [url, shot] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"],
});
const errors = [];
try {
  const page = await browser.newPage({ viewport: { width: 1366, height: 860 } });
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(url);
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
