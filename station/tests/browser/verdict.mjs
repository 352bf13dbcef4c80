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
  // Legible whatever the field's shape: the picture's title is page text of at least 14 px;
  // the two vehicles stand together at the end and their labels do not overlap.
  const legible = await page.evaluate(() => {
    const title = document.querySelector("#caption div");
    const labels = [...document.querySelectorAll("#live .marker text")].map((t) => t.getBoundingClientRect());
    const [a, b] = labels;
    const overlap = a && b && a.left < b.right && b.left < a.right && a.top < b.bottom && b.top < a.bottom;
    return { title: title?.textContent, title_px: title ? parseFloat(getComputedStyle(title).fontSize) : 0, labels: labels.length, overlap };
  });
  // A docked UAV is drawn where its UGV is, not where its own state says: move the UGV's last
  // state 3 m east on the page and redraw.
  const docked = await page.evaluate(() => {
    const all = [...vehicles.values()];
    const uav = all.find((v) => v.kind === "uav"), ugv = all.find((v) => v.kind === "ugv");
    ugv.state = { ...ugv.state, x: ugv.state.x + 3 };
    draw(uav);
    const g = document.getElementById("marker-" + uav.id);
    return { mode: uav.state.mode, uav_x: uav.state.x, drawn_x: Number(g.dataset.x), ugv_x: ugv.state.x };
  });
  console.log(JSON.stringify({ ...verdict, docked, legible, errors }));
} catch (e) {
  console.log(JSON.stringify({ failed: String(e), errors }));
  process.exitCode = 1;
} finally {
  await browser.close();
}
