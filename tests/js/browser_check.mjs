// Drives Debian's chromium (headless, through playwright-core) against the page of
// `pursuit view` and prints what it saw as one JSON object.
//
// node browser_check.mjs URL [--screenshot PATH] [--wait S] [--chromium PATH] [--prefer-mode M]
//                          [--await-reset S]
//
// Loads the page, waits until robots are drawn, samples where they are drawn twice (WAIT s
// apart) and the canvas pixels under them, clicks the robot nearest to the goal on the canvas
// and waits for its polar diagram; with --await-reset it then prints {"phase": "ready"} and
// waits up to S s for the page to start a new run (the caller restarts the world); with
// --screenshot it saves a picture of the page.
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { chromium } from "playwright-core";

const args = process.argv.slice(2);
const url = args[0];
const option = (name, fallback) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : fallback;
};
const screenshot = option("--screenshot", null);
const waitS = Number(option("--wait", "1.5"));
const executablePath = option("--chromium", "/usr/bin/chromium");
const preferMode = option("--prefer-mode", null);
const awaitReset = Number(option("--await-reset", "0"));

const FLAGS = [
  "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
  "--disable-background-networking", "--disable-component-update", "--disable-sync",
];

const result = { url, errors: [], console: [] };
const profile = mkdtempSync(join(tmpdir(), "pursuit-view-chromium-"));
let context = null;
try {
  context = await chromium.launchPersistentContext(profile, {
    executablePath, headless: true, args: FLAGS, viewport: { width: 1400, height: 1000 },
  });
  const page = context.pages()[0] || (await context.newPage());
  page.on("pageerror", (e) => result.errors.push(String(e)));
  page.on("console", (m) => { if (m.type() === "error") result.console.push(m.text()); });
  const response = await page.goto(url, { waitUntil: "load", timeout: 20000 });
  result.status = response ? response.status() : null;
  await page.waitForFunction(() => window.pursuitView && window.pursuitView.drawn.length > 0,
                             null, { timeout: 20000 });
  const sample = () => page.evaluate(() => {
    const v = window.pursuitView, canvas = document.getElementById("arena");
    const g = canvas.getContext("2d");
    // A robot is drawn when the pixel at its centre is not the white background.
    const inked = v.drawn.filter(([, x, y]) => {
      const [r, gr, b, a] = g.getImageData(Math.round(x), Math.round(y), 1, 1).data;
      return a > 0 && !(r > 250 && gr > 250 && b > 250);
    }).length;
    return { tick: v.frame.tick, stamp: v.frame.stamp, frames: v.frames, draws: v.draws,
             drawn: v.drawn, inked, gen: v.gen, rows: document.querySelectorAll("#table tbody tr").length,
             tickText: document.getElementById("tick").textContent,
             trails: Object.keys(v.trails).length };
  });
  result.first = await sample();
  await page.waitForTimeout(waitS * 1000);
  result.second = await sample();
  const before = new Map(result.first.drawn.map(([id, x, y]) => [id, [x, y]]));
  result.moved = result.second.drawn.filter(([id, x, y]) => {
    const p = before.get(id);
    return p && Math.hypot(x - p[0], y - p[1]) > 0.5;
  }).length;
  // Click the robot drawn nearest to the goal (with --prefer-mode, the nearest in that mode).
  const target = await page.evaluate((mode) => {
    const v = window.pursuitView;
    const byRange = v.frame.robots.slice().sort((a, b) => (a[8] ?? 1e9) - (b[8] ?? 1e9));
    const id = (byRange.find((r) => r[6] === mode) || byRange[0])[0];
    const [, x, y] = v.drawn.find((d) => d[0] === id);
    const canvas = document.getElementById("arena"), rect = canvas.getBoundingClientRect();
    return { id, x: rect.left + x * rect.width / canvas.width, y: rect.top + y * rect.height / canvas.height };
  }, preferMode);
  await page.mouse.click(target.x, target.y);
  await page.waitForFunction(() => window.pursuitView.focus !== null && window.pursuitView.polarDraws > 0,
                             null, { timeout: 10000 });
  result.clicked = target.id;
  result.polar = await page.evaluate(() => {
    const box = document.getElementById("polar"), canvas = document.getElementById("polar-canvas");
    const data = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
    let inked = 0;
    for (let i = 3; i < data.length; i += 4) if (data[i] > 0) inked += 1;
    return { hidden: box.hidden, robot: box.dataset.robot, selected: window.pursuitView.selected,
             focusRobot: window.pursuitView.focus.robot_id, mode: window.pursuitView.focus.mode,
             blocked: window.pursuitView.focus.blocked.length, inkedPixels: inked,
             info: document.getElementById("polar-info").textContent };
  });
  if (awaitReset > 0) {
    // Say so, then wait for the page to start over (the caller restarts the world).
    const before = await page.evaluate(() => ({ gen: window.pursuitView.gen,
      longest: Math.max(...Object.values(window.pursuitView.trails).map((t) => t.length)) }));
    process.stdout.write(JSON.stringify({ phase: "ready", ...before }) + "\n");
    await page.waitForFunction((gen) => window.pursuitView.gen !== gen && window.pursuitView.frame
                               && window.pursuitView.drawn.length > 0, before.gen,
                               { timeout: awaitReset * 1000 });
    result.reset = await page.evaluate(() => ({
      gen: window.pursuitView.gen, tick: window.pursuitView.frame.tick,
      bodyGen: document.body.dataset.gen, drawn: window.pursuitView.drawn.length,
      longest: Math.max(...Object.values(window.pursuitView.trails).map((t) => t.length)) }));
    result.reset.before = before;
  }
  if (screenshot) {
    await page.waitForTimeout(300);
    await page.screenshot({ path: screenshot, fullPage: false });
    result.screenshot = screenshot;
  }
} catch (e) {
  result.errors.push(String(e && e.stack ? e.stack : e));
} finally {
  if (context) await context.close();
  rmSync(profile, { recursive: true, force: true });
}
process.stdout.write(JSON.stringify(result) + "\n");
process.exit(result.errors.length ? 1 : 0);
