// Drives Debian's headless Chromium (playwright-core, no downloaded browser)
// through a running server's dashboard and checks what a user would see:
//   node dashboard/tests/browser_test.mjs --url http://127.0.0.1:PORT/?token=T --out DIR [--objects N]
// Checks: the page loads with no console error and no failed request; the
// summary, the curves (every chart's canvas drawn, not blank), the objects
// table (N rows, sortable by a header click), the workers table and the
// configuration are present; clicking an object opens its affordance map in
// a WebGL view that is drawn (not blank). Screenshots: DIR/dashboard.png,
// DIR/map.png. Prints one line per check; exit 0 only if all pass, 77 when
// Chromium cannot start.
import { chromium } from "playwright-core";
import { mkdirSync } from "node:fs";

function arg(name, fallback) {
  const i = process.argv.indexOf(name);
  return i > 0 && i + 1 < process.argv.length ? process.argv[i + 1] : fallback;
}
const url = arg("--url");
const out = arg("--out", ".");
const expectObjects = Number(arg("--objects", "0"));
const chromiumPath = arg("--chromium", process.env.CHROMIUM || "/usr/bin/chromium");
if (!url) {
  console.error("usage: browser_test.mjs --url URL --out DIR [--objects N] [--chromium PATH]");
  process.exit(2);
}
mkdirSync(out, { recursive: true });

const failures = [];
function check(ok, what) {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures.push(what);
}

// Share of a canvas's pixels that differ from its most common colour: 0 for
// a blank canvas. WebGL canvases are copied through a 2-D canvas
// (the page creates its renderer with preserveDrawingBuffer).
async function drawnShare(page, selector) {
  return page.evaluate((sel) => {
    const src = document.querySelector(sel);
    if (!src) return -1;
    const c = document.createElement("canvas");
    c.width = src.width;
    c.height = src.height;
    const g = c.getContext("2d");
    g.drawImage(src, 0, 0);
    const px = g.getImageData(0, 0, c.width, c.height).data;
    const counts = new Map();
    for (let i = 0; i < px.length; i += 4) {
      const k = (px[i] << 16) | (px[i + 1] << 8) | px[i + 2] | (px[i + 3] << 24);
      counts.set(k, (counts.get(k) || 0) + 1);
    }
    const top = Math.max(...counts.values());
    return 1 - top / (px.length / 4);
  }, selector);
}

let browser;
try {
  browser = await chromium.launch({
  executablePath: chromiumPath,
  headless: true,
  // As root and with no network beyond loopback (docs/DASHBOARD.md): no
  // sandbox, no background networking; WebGL through SwiftShader (no GPU).
  args: ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
  });
} catch (e) {
  // Exit 77: the caller reports a skip (Chromium missing or unable to start
  // here), not a failure of the page.
  console.log(`SKIP chromium at ${chromiumPath} cannot start: ${String(e.message || e).split("\n")[0]}`);
  process.exit(77);
}
let code = 1;
const consoleErrors = [];
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1100 } });
  page.on("console", (m) => { if (m.type() === "error") consoleErrors.push(m.text()); });
  page.on("pageerror", (e) => consoleErrors.push(String(e)));
  const failedRequests = [];
  page.on("requestfailed", (r) => failedRequests.push(r.url()));
  page.on("response", (r) => { if (r.status() >= 400) failedRequests.push(`${r.status()} ${r.url()}`); });

  // Generous: on a loaded 2-core machine (training runs beside the suite)
  // the first load took over 30 s.
  page.setDefaultTimeout(90000);
  await page.goto(url, { waitUntil: "load", timeout: 90000 });
  await page.waitForSelector("body[data-ready='1']", { timeout: 90000 });
  const summary = await page.textContent("#summary");
  check(/iteration \d+/.test(summary), `summary shows the iteration: "${summary.trim()}"`);
  check(await page.isHidden("#error"), "no error banner");

  await page.waitForSelector("#chart-success canvas", { timeout: 90000 });
  const charts = await page.$$eval(".chart", (els) => els.map((e) => e.id));
  check(charts.includes("chart-success") && charts.includes("chart-losses") && charts.includes("chart-rate") &&
        charts.includes("chart-cores"),
        `curves drawn: ${charts.join(", ")}`);
  for (const id of charts) {
    const share = await drawnShare(page, `#${id} canvas`);
    check(share > 0.005, `${id} is not blank (${(100 * share).toFixed(1)} % of pixels drawn)`);
  }

  const rows = await page.$$eval("#objects tbody tr", (trs) => trs.map((t) => t.dataset.objectId));
  check(rows.length > 0 && (expectObjects === 0 || rows.length === expectObjects),
        `objects table: ${rows.length} rows${expectObjects ? ` (expected ${expectObjects})` : ""}`);
  await page.click("#objects th[data-key='object_id']");  // sorted ascending already: now descending
  const resorted = await page.$$eval("#objects tbody tr", (trs) => trs.map((t) => t.dataset.objectId));
  check(rows.length < 2 || resorted[0] === rows.slice().sort().reverse()[0], "a header click sorts the table");
  const workers = await page.$$eval("#workers tbody tr", (trs) => trs.length);
  check(workers > 0, `workers table: ${workers} rows`);
  const config = await page.textContent("#config");
  check(config.includes('"task"'), "configuration shown");
  await page.screenshot({ path: `${out}/dashboard.png`, fullPage: true });

  await page.click("#objects tbody tr:first-child");
  await page.waitForSelector("#map-view[data-points]", { timeout: 90000 });
  const points = Number(await page.getAttribute("#map-view", "data-points"));
  check(points > 0, `map opened with ${points} points: ${await page.textContent("#map-title")}`);
  const mapShare = await drawnShare(page, "#map-view canvas");
  check(mapShare > 0.005, `the 3-D map view is not blank (${(100 * mapShare).toFixed(1)} % of pixels drawn)`);
  const box = await page.$("#map-view canvas");
  const b = await box.boundingBox();
  await page.mouse.move(b.x + b.width / 2, b.y + b.height / 2);
  await page.mouse.down();
  await page.mouse.move(b.x + b.width / 2 + 120, b.y + b.height / 2 + 30, { steps: 8 });
  await page.mouse.up();
  check((await drawnShare(page, "#map-view canvas")) > 0.005, "the map view is still drawn after a drag (rotation)");
  const panel = await page.$("#map-panel");
  await panel.screenshot({ path: `${out}/map.png` });

  check(consoleErrors.length === 0, `no console errors${consoleErrors.length ? ": " + consoleErrors.join(" | ") : ""}`);
  check(failedRequests.length === 0, `no failed requests${failedRequests.length ? ": " + failedRequests.join(" | ") : ""}`);
  code = failures.length === 0 ? 0 : 1;
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
  if (consoleErrors.length) console.log(`console errors: ${consoleErrors.join(" | ")}`);
} finally {
  await browser.close();
}
console.log(code === 0 ? "PASS" : `FAIL (${failures.length} checks)`);
process.exit(code);
