// Drives the web view's command buttons in headless Chromium for station/tests/commands.rs,
// saying what it saw as JSON lines on stdout:
//   node commands.mjs URL SHOTS_DIR UAV UGV
// 1. hold (the UAV in the air): both answers logged as accepted, both cards say "held by the
//    operator", the UAV's marker stands still for 2 s while mission time goes on;
// 2. resume: accepted, the cards leave the hold, the UAV's marker moves again;
// 3. abort (the UAV in the air again): the UAV's answer accepted, its card says "failsafe to rdv";
// 4. end (two clicks): both accepted, the page shows the verdict "ended by the operator";
// a screenshot of each state (held.png, aborted.png, ended.png); no console error.
import { launch, open } from "./launch.mjs";

const [url, shots, uav, ugv] = process.argv.slice(2);
const say = (o) => console.log(JSON.stringify(o));
const browser = await launch();
const errors = [];
try {
  const page = await open(browser, url, errors);
  await page.waitForFunction(() => document.querySelectorAll("#live .marker").length === 2, null, { timeout: 20000 });
  const text = (id) => page.evaluate((id) => document.getElementById(id)?.textContent || "", id);
  const state = (id) => page.evaluate(async (id) => (await (await fetch("/api/vehicles/" + id)).json()).state, id);
  const marker = (id) => page.evaluate((id) => { const g = document.getElementById("marker-" + id); return g ? [g.dataset.x, g.dataset.y] : null; }, id);
  const until = async (what, limit) => {
    const t = Date.now();
    while (Date.now() - t < limit) {
      if (await what()) return (Date.now() - t) / 1000;
      await page.waitForTimeout(100);
    }
    return null;
  };
  const airborne = async () => ["cover", "fly"].includes((await state(uav))?.mode);
  const answers = (order) => page.evaluate((order) => [...document.querySelectorAll(`#command-log li[data-order=${order}]`)]
    .map((li) => ({ vehicle: li.dataset.vehicle, ok: li.classList.contains("accepted"), text: li.textContent })), order);

  // 1. Hold, with the UAV out on a sortie (covering: not yet on its way to the rendezvous,
  // where it would land first).
  const covering = async () => (await state(uav))?.mode === "cover";
  const up = await until(covering, 60000);
  await page.click("#cmd-hold");
  const holdLogged = await until(async () => (await answers("hold")).length === 2, 10000);
  const held = await until(async () => (await text("phase-" + uav)).includes("held by the operator")
    && (await text("phase-" + ugv)).includes("held by the operator"), 15000);
  const before = await marker(uav);
  const t0 = (await state(uav)).t;
  await page.waitForTimeout(2000);
  const after = await marker(uav);
  const t1 = (await state(uav)).t;
  await page.screenshot({ path: `${shots}/held.png`, fullPage: true });
  say({ step: "hold", airborne_after_s: up, logged_after_s: holdLogged, held_after_s: held, answers: await answers("hold"),
        stood: JSON.stringify(before) === JSON.stringify(after), mission_time_went_on_s: t1 - t0,
        uav_card: await text("phase-" + uav), uav_alerts: await text("alerts-" + uav), uav_orders: await text("orders-" + uav) });

  // 2. Resume.
  await page.click("#cmd-resume");
  const resumed = await until(async () => !(await text("phase-" + uav)).includes("held")
    && !(await text("phase-" + ugv)).includes("held"), 15000);
  const moved = await until(async () => JSON.stringify(await marker(uav)) !== JSON.stringify(after), 15000);
  say({ step: "resume", answers: await answers("resume"), resumed_after_s: resumed, moved_after_s: moved });

  // 3. Abort the next sortie under way.
  await until(async () => !(await airborne()), 60000);
  const again = await until(covering, 60000);
  await page.click("#cmd-abort");
  const aborted = await until(async () => /failsafe to rdv|at rendezvous/.test(await text("phase-" + uav)), 15000);
  await page.screenshot({ path: `${shots}/aborted.png`, fullPage: true });
  say({ step: "abort", airborne_after_s: again, answers: await answers("abort"), failsafe_after_s: aborted, uav_card: await text("phase-" + uav) });

  // 4. End: the first click arms the button, the second sends.
  await page.click("#cmd-end");
  const armed = (await text("cmd-end")).includes("Confirm");
  const sentEarly = (await answers("end")).length;
  await page.click("#cmd-end");
  const endLogged = await until(async () => (await answers("end")).length === 2, 10000);
  const verdict = await until(async () => (await text("verdict")).includes("ended by the operator"), 60000);
  await page.screenshot({ path: `${shots}/ended.png`, fullPage: true });
  say({ step: "end", armed, sent_on_first_click: sentEarly, answers: await answers("end"), verdict_after_s: verdict,
        verdict: await text("verdict"), cards: [await text("phase-" + uav), await text("phase-" + ugv)] });
  say({ step: "done", errors });
} catch (e) {
  say({ step: "failed", error: String(e), errors });
  process.exitCode = 1;
} finally {
  await browser.close();
}
