// The dashboard's job list on a server with many jobs: the queued and running ones
// first, then the newest finished, 50 at a time, with "older" to page back; and on a
// server that wants a token, a page without one is pointed at the token box; the
// studies table lists a study, and a click opens its cases.
// usage: node job_list.mjs URL [TOKEN_URL]   (prints what it saw as JSON)
import { chromium } from "playwright-core";

const [url, tokenUrl] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update"],
});
const seen = { page_errors: [] };
const statuses = (page) => page.$$eval("#jobs tbody tr", (rows) => rows.map((r) => r.children[2].textContent));
try {
  const page = await browser.newPage();
  page.on("pageerror", (e) => seen.page_errors.push(e.message));
  await page.goto(url);
  await page.waitForFunction(() => document.querySelectorAll("#jobs tbody tr").length > 50, null, { timeout: 20000 });
  seen.first_page = await statuses(page);
  seen.older_enabled = await page.isEnabled("#older");
  await page.click("#older");
  await page.waitForFunction(() => document.querySelectorAll("#jobs tbody tr").length < 50, null, { timeout: 20000 });
  seen.second_page = await statuses(page);
  seen.newer_enabled = await page.isEnabled("#newer");
  const cells = (table) => page.$$eval(`${table} tbody tr`, (rows) => rows.map((r) => [...r.children].map((c) => c.textContent)));
  await page.waitForFunction(() => document.querySelectorAll("#studies tbody tr").length > 0, null, { timeout: 20000 });
  seen.studies = await cells("#studies");
  await page.click("#studies tbody tr");
  await page.waitForFunction(() => !document.getElementById("study-cases").hidden, null, { timeout: 20000 });
  seen.study_cases = await cells("#study-cases");
  if (tokenUrl) {
    const guarded = await browser.newPage();
    await guarded.goto(tokenUrl);
    await guarded.waitForFunction(() => document.getElementById("jobs-note").textContent.length > 0, null, { timeout: 20000 });
    seen.token_note = await guarded.textContent("#jobs-note");
  }
} catch (e) {
  seen.failure = String(e);
} finally {
  await browser.close();
}
console.log(JSON.stringify(seen));
