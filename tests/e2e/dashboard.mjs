// Drives the dashboard in headless Chromium: a bad value gets its error next to its
// field; a job submitted from a preset edited as JSON streams 10^5 stress samples into
// the plots and reaches `succeeded`, then shows its profiles and scalogram; a sweep
// with a bad point is refused with the point named, a 2 x 2 sweep fills its table
// and heat map.
// usage: node dashboard.mjs URL SCREENSHOT.png   (prints what it saw as JSON)
import { chromium } from "playwright-core";

const [url, screenshot] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu"],
});
const seen = { page_errors: [] };
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  page.on("pageerror", (e) => seen.page_errors.push(e.message));
  // (the browser logs the intended 422 as a failed resource: not a page error)
  page.on("console", (m) => m.type() === "error" && !m.text().startsWith("Failed to load resource") && seen.page_errors.push(m.text()));
  await page.goto(url);
  await page.waitForSelector("#preset option", { state: "attached" });
  await page.selectOption("#preset", "quick-couette");

  // an out-of-range value: the server's message lands next to the field
  const phi = page.locator('[data-path="scene.solid_fraction"]');
  await phi.fill("0.9");
  await phi.press("Tab");
  await page.click("#submit");
  const note = page.locator('[data-path="scene.solid_fraction"] + .error');
  await note.waitFor({ timeout: 10000 });
  seen.field_error = await note.textContent();

  // the preset edited as JSON: finer stress bins, 100 000 samples
  const spec = JSON.parse(await page.inputValue("#spec"));
  spec.scene.solid_fraction = 0.4;
  spec.run.until.t_star = 50;
  spec.observe.stress_bin_t_star = 0.0005;
  await page.evaluate(() => { document.querySelector("details").open = true; });
  await page.fill("#spec", JSON.stringify(spec));
  await page.locator("#spec").dispatchEvent("change");
  await page.click("#submit");
  await page.waitForFunction(() => document.getElementById("job-status").textContent === "succeeded", null, { timeout: 120000 });
  await page.waitForFunction(() => window.granflow.state.stress[0].length === 100000 && window.granflow.plots.profiles, null, { timeout: 30000 });
  await page.waitForFunction(() => document.getElementById("scalogram").naturalWidth > 0, null, { timeout: 30000 });
  await page.waitForTimeout(500); // one more draw
  Object.assign(seen, await page.evaluate(() => {
    const { plots, state } = window.granflow;
    const finite = (xs) => xs.every((x) => Number.isFinite(x));
    return {
      status: document.getElementById("job-status").textContent,
      stress_points: plots.stress.data[0].length,
      stress_finite: finite(plots.stress.data[1]) && finite(plots.stress.data[2]),
      stress_t_increasing: plots.stress.data[0].every((t, i, a) => i === 0 || t > a[i - 1]),
      q6_points: plots.q6.data[0].length,
      pdf_bins: plots.pdf.data[0].length,
      pdf_integral: plots.pdf.data[1].reduce((s, d) => s + d, 0) * (plots.pdf.data[0][1] - plots.pdf.data[0][0]),
      profile_points: plots.profiles.data[0].length,
      scalogram_width: document.getElementById("scalogram").naturalWidth,
      jobs_listed: document.querySelectorAll("#jobs tbody tr").length,
      shown_count: Number(document.getElementById("stress-count").textContent),
      streamed: state.stress[0].length,
    };
  }));

  // a sweep of a short version of the preset: a bad point is named, then a 2 x 2
  // sweep runs and fills its table and heat map
  const short = JSON.parse(await page.inputValue("#spec"));
  short.run.until.t_star = 2;
  short.observe = { q6: { every_t_star: 0.5 } };
  await page.fill("#spec", JSON.stringify(short));
  await page.locator("#spec").dispatchEvent("change");
  await page.fill("#axes", JSON.stringify({ "scene.solid_fraction": [0.4, 0.95] }));
  await page.click("#submit-sweep");
  await page.locator("#sweep-errors .error").first().waitFor({ timeout: 10000 });
  seen.sweep_error = await page.locator("#sweep-errors").textContent();
  await page.fill("#axes", JSON.stringify({ "scene.shear_rate": [5, 10], "material.friction": [0, 0.5] }));
  await page.click("#submit-sweep");
  await page.waitForFunction(() => document.getElementById("sweep-status").textContent === "finished", null, { timeout: 120000 });
  await page.waitForFunction(() => window.granflow.heatmap && window.granflow.heatmap.cells.length === 4, null, { timeout: 10000 });
  seen.heatmap = await page.evaluate(() => {
    const { xs, ys, cells } = window.granflow.heatmap;
    return { xs, ys, cells: cells.length, finite: cells.every((c) => Number.isFinite(c.value)), value: document.getElementById("heat-value").value };
  });
  seen.sweep_rows = await page.locator("#sweep-table tbody tr").count();
  await page.screenshot({ path: screenshot, fullPage: true });
} catch (e) {
  seen.failure = String(e);
} finally {
  await browser.close();
}
console.log(JSON.stringify(seen));
