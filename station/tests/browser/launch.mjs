// What the browser scripts share: Debian's Chromium through playwright-core (no browser
// download), and a page at the size the tests use that collects its console errors.
import { chromium } from "playwright-core";

export const launch = () => chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"],
});

// A page of `browser` at `url`, its console errors and page errors pushed to `errors`.
export async function open(browser, url, errors) {
  const page = await browser.newPage({ viewport: { width: 1366, height: 860 } });
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(url);
  return page;
}
