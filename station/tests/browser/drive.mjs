// Drives the ground station's web view in headless Chromium (Debian's chromium, through
// playwright-core) for station/tests/web.rs, and says what it saw as JSON lines on stdout:
//   node drive.mjs URL SCREENSHOT.png VEHICLE
// 1. the page loads; every vehicle of /api/vehicles gets a marker on the map;
// 2. a marker moves and the UAV's battery reading changes; the card's next rendezvous is the
//    map's circle of that number;
// 3. prints {"step":"kill"}: the caller kills VEHICLE's agent; the page must show it down,
//    then (once the caller has started it again) up;
// 4. prints {"step":"cut"}: the caller cuts the link (its proxy drops every connection); the page
//    must show the stream lost and keep its markers; after {"step":"restore"} it must reconnect;
//    on a tablet-sized screen nothing is wider than the screen;
// 5. saves the screenshot; prints {"step":"done","errors":[...console errors...]}.
import { launch, open } from "./launch.mjs";

const [url, shot, victim] = process.argv.slice(2);
const say = (o) => console.log(JSON.stringify(o));
const browser = await launch();
const errors = [];
try {
  const page = await open(browser, url, errors);
  const vehicles = await page.evaluate(async () => (await (await fetch("/api/vehicles")).json()).map((v) => v.id));
  await page.waitForFunction((n) => document.querySelectorAll("#live .marker").length === n, vehicles.length, { timeout: 20000 });
  say({ step: "markers", vehicles });
  const read = () => page.evaluate(() => ({
    markers: [...document.querySelectorAll("#live .marker")].map((g) => [g.id, g.dataset.x, g.dataset.y]),
    battery: [...document.querySelectorAll("[id^=battery-]")].map((e) => e.textContent),
  }));
  const first = await read();
  const t0 = Date.now();
  let moved = false, charged = false, now = first;
  while (Date.now() - t0 < 30000 && !(moved && charged)) {
    await page.waitForTimeout(250);
    now = await read();
    moved = moved || JSON.stringify(now.markers) !== JSON.stringify(first.markers);
    charged = charged || JSON.stringify(now.battery) !== JSON.stringify(first.battery);
  }
  say({ step: "moving", moved, battery_changed: charged, first: first.battery, later: now.battery });
  // One numbering: the card's "next rendezvous N at (x, y)" is the circle the map labels N
  // (the nearest circle on screen to where (x, y) is drawn). Before, the cards counted from 0
  // and the map from 1.
  const numbering = await page.evaluate(() => {
    const card = [...document.querySelectorAll("[id^=next-]")].map((e) => e.textContent)
      .map((t) => t.match(/next rendezvous (-?\d+) at \((-?[\d.]+), (-?[\d.]+)\)/)).find((m) => m);
    if (!card) return { card: null };
    const [, n, x, y] = card;
    const root = document.querySelector("#map svg");
    const probe = svgEl("circle", { r: 1 });
    const [px, py] = frame(mission(current))(Number(x), Number(y));
    probe.setAttribute("cx", px);
    probe.setAttribute("cy", py);
    document.getElementById("live").append(probe);
    const centre = (e) => { const b = e.getBoundingClientRect(); return [b.x + b.width / 2, b.y + b.height / 2]; };
    const [cx, cy] = centre(probe);
    probe.remove();
    let best = null;
    for (const c of root.querySelectorAll("circle[r='8']")) {
      const label = c.nextElementSibling;
      if (!label || label.tagName !== "text") continue;
      const [ax, ay] = centre(c);
      const d = Math.hypot(ax - cx, ay - cy);
      if (!best || d < best.d) best = { d, label: label.textContent };
    }
    return { card: Number(n), circle: best ? Number(best.label) : null, off_px: best ? best.d : null };
  });
  say({ step: "numbering", ...numbering });
  // Countdowns: the next rendezvous says how long until each vehicle's ETA (or how long it is
  // overdue), from that vehicle's own mission time, or how long a vehicle already there has
  // been there.
  const countdowns = await page.evaluate(() => [...document.querySelectorAll("[id^=next-]")]
    .map((e) => e.textContent)
    .filter((t) => /UAV ((in|overdue) \d+ s \(ETA \d+ s\)|there for \d+ s \(since \d+ s\)), UGV ((in|overdue) \d+ s \(ETA \d+ s\)|there for \d+ s \(since \d+ s\))/.test(t)));
  const positions = await page.evaluate(() => [...document.querySelectorAll("[id^=pos-]")].map((e) => e.textContent));
  say({ step: "countdowns", countdowns, positions });
  const badge = () => page.evaluate((id) => document.getElementById("up-" + id)?.textContent, victim);
  const waitBadge = async (want, limit) => {
    const t = Date.now();
    while (Date.now() - t < limit) {
      if ((await badge()) === want) return (Date.now() - t) / 1000;
      await page.waitForTimeout(100);
    }
    return null;
  };
  say({ step: "kill", vehicle: victim, badge: await badge() });
  const down = await waitBadge("down", 15000);
  say({ step: "down", after_s: down });
  const up = await waitBadge("up", 30000);
  say({ step: "up", after_s: up });
  // The agent down beeped once (the page's alarm counts what it sounded); the mute button
  // turns the sound off and the browser remembers it.
  const alarm = await page.evaluate(() => ({ ...window.agcvgAlarm }));
  await page.click("#mute");
  const muted = await page.evaluate(() => ({ muted: window.agcvgAlarm.muted, stored: localStorage.getItem("agcvg-muted"), label: document.getElementById("mute").textContent }));
  await page.click("#mute");
  say({ step: "alarm", ...alarm, after_mute: muted });
  // Zoom and pan: the map's view box shrinks, the markers keep their size on screen, the whole
  // map comes back.
  const box = () => page.evaluate(() => {
    const vb = document.querySelector("#map svg").viewBox.baseVal;
    const m = document.querySelector("#live .marker").getBoundingClientRect();
    return { w: vb.width, x: vb.x, marker: m.width };
  });
  const z0 = await box();
  await page.click("#zoom-in");
  await page.click("#zoom-in");
  const z1 = await box();
  const map = await page.$("#map svg");
  const r = await map.boundingBox();
  await page.mouse.move(r.x + r.width / 2, r.y + r.height / 2);
  await page.mouse.down();
  await page.mouse.move(r.x + r.width / 2 - 120, r.y + r.height / 2, { steps: 4 });
  await page.mouse.up();
  const z2 = await box();
  await page.click("#zoom-fit");
  const z3 = await box();
  say({ step: "zoom", before: z0, zoomed: z1, panned: z2, fit: z3 });
  // The link drops (the caller's proxy cuts every connection and refuses new ones): the page
  // says so and keeps what it had; once the link is back it reconnects by itself.
  const banner = () => page.evaluate(() => !document.getElementById("banner").hidden);
  const errorsOnline = errors.length;
  say({ step: "cut" });
  let lost = null;
  for (const t0 = Date.now(); Date.now() - t0 < 15000;) {
    if (await banner()) { lost = (Date.now() - t0) / 1000; break; }
    await page.waitForTimeout(100);
  }
  const markersKept = await page.evaluate(() => document.querySelectorAll("#live .marker").length);
  say({ step: "restore" });
  let back = null;
  for (const t0 = Date.now(); Date.now() - t0 < 30000;) {
    if (!(await banner())) { back = (Date.now() - t0) / 1000; break; }
    await page.waitForTimeout(100);
  }
  say({ step: "reconnect", lost_after_s: lost, markers_kept: markersKept, back_after_s: back });
  // A tablet: one column, nothing wider than the screen.
  await page.setViewportSize({ width: 820, height: 1180 });
  await page.waitForTimeout(300);
  const tablet = await page.evaluate(() => ({
    overflow: document.documentElement.scrollWidth > window.innerWidth,
    map_width: document.querySelector("#map svg").getBoundingClientRect().width,
  }));
  say({ step: "tablet", ...tablet });
  await page.setViewportSize({ width: 1366, height: 860 });
  await page.waitForTimeout(500);
  await page.screenshot({ path: shot, fullPage: true });
  // With the link cut, the browser itself logs the failed requests (net::ERR_...): expected;
  // anything else (a script error) is not.
  const unexpected = errors.filter((e, k) => k < errorsOnline || !/net::ERR_|Failed to load resource/.test(e));
  say({ step: "done", errors: unexpected, offline_network_errors: errors.length - unexpected.length, screenshot: shot });
} catch (e) {
  say({ step: "failed", error: String(e), errors });
  process.exitCode = 1;
} finally {
  await browser.close();
}
