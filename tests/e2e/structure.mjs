// The structure view in headless Chromium: a Couette job with a crystal slab
// (the fig. 3 preset, shortened) streams its layer profiles and decimated snapshots;
// while it runs the profile panel moves on from one t* to the next and the Y-Z
// projection draws the snapshot; when it has finished, its figures and file links
// appear. A screenshot is taken while it runs.
// usage: node structure.mjs URL SCREENSHOT.png   (prints what it saw as JSON)
import { chromium } from "playwright-core";

const [url, screenshot] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu"],
});
const seen = { page_errors: [] };
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1300 } });
  page.on("pageerror", (e) => seen.page_errors.push(e.message));
  page.on("console", (m) => m.type() === "error" && !m.text().startsWith("Failed to load resource") && seen.page_errors.push(m.text()));
  await page.goto(url);
  await page.waitForSelector("#preset option", { state: "attached" });
  await page.selectOption("#preset", "fig3-layered");
  const spec = JSON.parse(await page.inputValue("#spec"));
  spec.run.until.t_star = 12;
  await page.evaluate(() => { document.querySelector("details").open = true; });
  await page.fill("#spec", JSON.stringify(spec));
  await page.locator("#spec").dispatchEvent("change");
  await page.click("#submit");

  // while it runs: two readings of the panel, a profile apart
  const reading = () => page.evaluate(() => {
    const { state, plots, projection } = window.granflow;
    const layers = plots.layers ? plots.layers.data : [[], [], [], []];
    const q6 = layers[3].filter((x) => x != null);
    return {
      status: document.getElementById("job-status").textContent,
      label: document.getElementById("profile-time").textContent,
      profiles: state.profiles,
      t_star: state.layers ? state.layers.t_star : null,
      layers: layers[0].length,
      phi_max: Math.max(...layers[1].filter((x) => x != null)),
      q6_max: q6.length ? Math.max(...q6) : null,
      projection: projection || null,
      positions_label: document.getElementById("positions-time").textContent,
    };
  });
  await page.waitForFunction(() => window.granflow.state.profiles >= 2 && window.granflow.projection, null, { timeout: 120000 });
  await page.waitForTimeout(300);
  seen.first = await reading();
  const before = seen.first.profiles;
  await page.waitForFunction((n) => window.granflow.state.profiles > n, before, { timeout: 60000 });
  await page.waitForTimeout(300);
  seen.second = await reading();
  await page.locator("#plot-layers").scrollIntoViewIfNeeded();
  await page.screenshot({ path: screenshot, fullPage: true });

  // finished: the figures it wrote and a link per file
  await page.waitForFunction(() => document.getElementById("job-status").textContent === "succeeded", null, { timeout: 180000 });
  await page.waitForFunction(() => document.querySelectorAll("#files li").length > 0, null, { timeout: 30000 });
  await page.waitForFunction(() => [...document.querySelectorAll("#figures img")].every((i) => i.naturalWidth > 0), null, { timeout: 30000 });
  Object.assign(seen, await page.evaluate(() => ({
    files: [...document.querySelectorAll("#files a")].map((a) => a.textContent),
    figures: [...document.querySelectorAll("#figures img")].map((i) => [i.alt, i.naturalWidth]),
  })));
} catch (e) {
  seen.failure = String(e);
} finally {
  await browser.close();
}
console.log(JSON.stringify(seen));
