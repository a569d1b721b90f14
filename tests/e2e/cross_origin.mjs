// A page of another local origin tries to submit and cancel jobs on a granflow
// server without a token, as a browser lets any page do by default: a `no-cors`
// fetch with a text/plain body, and a form POST. Then it reads, without a browser,
// what the server holds.
// usage: node cross_origin.mjs GRANFLOW_URL   (prints what it saw as JSON)
import http from "node:http";
import { chromium } from "playwright-core";

const [target] = process.argv.slice(2);
const spec = JSON.stringify({ scene: { kind: "box", particles: 300 }, run: { until: { collisions_per_particle: 1 } } });
const page_html = `<!doctype html><body>
<form id="f" method="POST" action="${target}v1/jobs/job-00000001/cancel"><input name="x" value="1"></form>
<iframe name="sink"></iframe>
<script>
  window.done = (async () => {
    const results = {};
    try {
      await fetch("${target}v1/jobs", { method: "POST", mode: "no-cors", headers: { "Content-Type": "text/plain" }, body: ${JSON.stringify(spec)} });
      results.fetch = "sent";
    } catch (e) { results.fetch = "error " + e; }
    document.getElementById("f").target = "sink";
    document.getElementById("f").submit();
    results.form = "sent";
    return results;
  })();
</script></body>`;
const server = http.createServer((_, res) => { res.writeHead(200, { "content-type": "text/html" }); res.end(page_html); });
await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
const other = `http://localhost:${server.address().port}/`;
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update"],
});
const seen = { page: other };
try {
  const page = await browser.newPage();
  const answers = [];
  page.on("response", (r) => r.url().startsWith(target) && answers.push(r.status()));
  await page.goto(other);
  seen.sent = await page.evaluate(() => window.done);
  await page.waitForTimeout(1000);
  seen.answers = answers;
  // what the server holds, asked without a browser (no Origin)
  const jobs = await (await fetch(`${target}v1/jobs`)).json();
  seen.jobs_listed = jobs.results.length;
} catch (e) {
  seen.failure = String(e);
} finally {
  await browser.close();
  server.close();
}
console.log(JSON.stringify(seen));
