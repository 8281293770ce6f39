// The viewer's web page in headless Chromium, driven like a user: waits for
// the first full frame of the built-in Cornell box, picks a ray (the Figure 1
// overlay) and drags to orbit, and checks that the canvas shows the scene
// and that the orbit changed it; then opens an OBJ dropped on the page and
// a file that is not an OBJ through the file picker, which must give an
// error while the scene shown stays. Then the build worker: a large OBJ
// (a height field of about 300,000 triangles, made here) is opened while
// the mouse orbits, and the page must keep drawing frames while the worker
// builds its grid, the orbit must submit new views meanwhile, and the new
// scene must appear; the same upload on a page without `Worker` must fall
// back to the build on the page, and say so; a newer upload must supersede
// an older one still building. Prints the first-frame time, the longest
// gap between animation frames during each large upload, and writes the
// screenshot after the orbit. WEB_BUILD_RUNS=k repeats the large upload k
// times on each page, interleaved, and prints the fastest and median.
//
// Usage: node web.mjs URL SCREENSHOT.png   (run by .ci/web, which serves the
// page at URL and installs playwright-core; PLAYWRIGHT_DIR says where.)
// The page reports its progress in data attributes on its canvas
// (apps/viewer/src/web.rs); pixels are read from Playwright's screenshots.

import { createRequire } from "node:module";
import { writeFileSync } from "node:fs";

const require = createRequire(`${process.env.PLAYWRIGHT_DIR ?? process.cwd()}/`);
const { chromium } = require("playwright-core");

const [url, screenshotPath] = process.argv.slice(2);
if (!url || !screenshotPath) {
  console.error("usage: node web.mjs URL SCREENSHOT.png");
  process.exit(2);
}

// The page's size in CSS pixels (device scale 1); the side panel takes the
// left PANEL points (app.rs's PANEL_WIDTH plus its frame), the image the rest.
const WIDTH = 1100;
const HEIGHT = 700;
const PANEL = 345;
// Long enough for a first frame on a loaded 2-core machine with software
// WebGL; only reached if the page is broken.
const PATIENCE_MS = 240_000;

const TETRAHEDRON =
  "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
// The large OBJ's height field: QUADS × QUADS quads, two triangles each
// (304,200 triangles, about 8 MB of text).
const QUADS = 390;
const RUNS = Number(process.env.WEB_BUILD_RUNS ?? 1);

// The first bytes of a PNG file: not text, so not an OBJ.
const NOT_AN_OBJ = Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0, 0, 0, 13]);

function fail(message) {
  throw new Error(message);
}

const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor((xs.length - 1) / 2)];

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: [
    "--no-sandbox",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    // WebGL without a GPU: SwiftShader.
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--ignore-gpu-blocklist",
  ],
});

try {
  const page = await browser.newPage({ viewport: { width: WIDTH, height: HEIGHT } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => {
    if (m.type() === "error") errors.push(m.text());
  });

  const attr = (name) =>
    page.evaluate((n) => document.getElementById("gridtrace")?.getAttribute(n) ?? null, name);
  // Resolves after the page has drawn `n` more frames, so that input sent
  // before has been handled and what was submitted is known.
  const frames = (n) =>
    page.evaluate(
      (k) =>
        new Promise((done) => {
          const step = () => (k-- <= 0 ? done() : requestAnimationFrame(step));
          requestAnimationFrame(step);
        }),
      n,
    );
  // Waits until the view on screen is finished: the last full-resolution
  // frame is of the newest view submitted.
  const settled = async (what) => {
    await frames(3);
    await page
      .waitForFunction(
        () => {
          const c = document.getElementById("gridtrace");
          const s = c?.getAttribute("data-submitted");
          return s !== null && s !== undefined && c.getAttribute("data-final") === s;
        },
        null,
        { timeout: PATIENCE_MS, polling: 100 },
      )
      .catch(() => fail(`gave up waiting for ${what}; page errors: ${errors.join(" | ")}`));
    await frames(2);
  };
  // The image area of a screenshot as RGBA, decoded by the page itself.
  const pixels = (png) =>
    page.evaluate(
      async ([b64, x0]) => {
        const img = new Image();
        img.src = `data:image/png;base64,${b64}`;
        await img.decode();
        const c = new OffscreenCanvas(img.width, img.height);
        const g = c.getContext("2d");
        g.drawImage(img, 0, 0);
        const d = g.getImageData(x0, 0, img.width - x0, img.height);
        return { width: d.width, height: d.height, data: Array.from(d.data) };
      },
      [png.toString("base64"), PANEL],
    );
  const shot = async () => pixels(await page.screenshot());

  const start = Date.now();
  await page.goto(url);
  await settled("the first full frame");
  const firstFrameMs = Number(await attr("data-first-frame-ms"));
  console.log(`first full frame: ${firstFrameMs} ms after the page began loading`);
  console.log(`scene: ${await attr("data-scene")}`);

  // The Cornell box: its red and green walls are on screen.
  const cornell = await shot();
  const share = (img, test) => {
    let n = 0;
    for (let i = 0; i < img.data.length; i += 4) {
      if (test(img.data[i], img.data[i + 1], img.data[i + 2])) n++;
    }
    return n / (img.width * img.height);
  };
  const red = (r, g, b) => r > 80 && r > 1.6 * g && r > 1.6 * b;
  const green = (r, g, b) => g > 60 && g > 1.4 * r && g > 1.4 * b;
  const colours = (img) => {
    const seen = new Set();
    for (let i = 0; i < img.data.length; i += 4) {
      seen.add((img.data[i] >> 3) * 1024 + (img.data[i + 1] >> 3) * 32 + (img.data[i + 2] >> 3));
    }
    return seen.size;
  };
  const [r0, g0, c0] = [share(cornell, red), share(cornell, green), colours(cornell)];
  console.log(
    `first frame: ${(100 * r0).toFixed(1)}% red wall, ${(100 * g0).toFixed(1)}% green wall, ${c0} colours`,
  );
  if (r0 < 0.02 || g0 < 0.02 || c0 < 50) fail("the canvas does not show the Cornell box");

  // Pick a ray on the back wall (the Figure 1 overlay), then orbit.
  const cx = PANEL + (WIDTH - PANEL) / 2;
  const cy = HEIGHT / 2;
  await page.mouse.click(cx + 20, cy - 40);
  await settled("the picked ray");
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  for (let i = 1; i <= 20; i++) {
    await page.mouse.move(cx + 4 * i, cy + i);
    await frames(1);
  }
  await page.mouse.up();
  await settled("the frame after the orbit");
  const png = await page.screenshot();
  writeFileSync(screenshotPath, png);
  const orbited = await pixels(png);
  let changed = 0;
  for (let i = 0; i < orbited.data.length; i += 4) {
    const d = Math.max(
      Math.abs(orbited.data[i] - cornell.data[i]),
      Math.abs(orbited.data[i + 1] - cornell.data[i + 1]),
      Math.abs(orbited.data[i + 2] - cornell.data[i + 2]),
    );
    if (d > 40) changed++;
  }
  const moved = changed / (orbited.width * orbited.height);
  const [r1, g1] = [share(orbited, red), share(orbited, green)];
  console.log(
    `after the orbit: ${(100 * moved).toFixed(1)}% of the image changed; ` +
      `${(100 * r1).toFixed(1)}% red, ${(100 * g1).toFixed(1)}% green`,
  );
  if (moved < 0.05) fail("the orbit did not change the picture");
  if (r1 + g1 < 0.02) fail("after the orbit the canvas no longer shows the scene");

  // An OBJ dropped on the page opens.
  const dropped = await page.evaluateHandle((text) => {
    const t = new DataTransfer();
    t.items.add(new File([text], "tetrahedron.obj", { type: "text/plain" }));
    return t;
  }, TETRAHEDRON);
  await page.dispatchEvent("#gridtrace", "dragenter", { dataTransfer: dropped });
  await page.dispatchEvent("#gridtrace", "dragover", { dataTransfer: dropped });
  await page.dispatchEvent("#gridtrace", "drop", { dataTransfer: dropped });
  await page
    .waitForFunction(
      () => document.getElementById("gridtrace")?.getAttribute("data-scene") === "tetrahedron.obj",
      null,
      { timeout: PATIENCE_MS, polling: 100 },
    )
    .catch(() => fail(`the dropped OBJ did not open; page errors: ${errors.join(" | ")}`));
  await settled("the tetrahedron's frame");
  const tetrahedron = await shot();
  console.log("a dropped OBJ opened");

  // A file that is not an OBJ, through the file picker: an error on the
  // page, and the tetrahedron stays.
  await page.setInputFiles("#gridtrace-open", {
    name: "photo.png",
    mimeType: "image/png",
    buffer: NOT_AN_OBJ,
  });
  await page
    .waitForFunction(
      () => (document.getElementById("gridtrace")?.getAttribute("data-error") ?? "").includes("photo.png"),
      null,
      { timeout: PATIENCE_MS, polling: 100 },
    )
    .catch(() => fail("a file that is not an OBJ gave no error"));
  await settled("the frame after the error");
  console.log(`a file that is not an OBJ: ${await attr("data-error")}`);
  if ((await attr("data-scene")) !== "tetrahedron.obj") fail("the error replaced the scene");
  const after = await shot();
  let same = 0;
  for (let i = 0; i < after.data.length; i += 4) {
    if (
      after.data[i] === tetrahedron.data[i] &&
      after.data[i + 1] === tetrahedron.data[i + 1] &&
      after.data[i + 2] === tetrahedron.data[i + 2]
    )
      same++;
  }
  if (same / (after.width * after.height) < 0.99) fail("the picture changed after the error");
  if (errors.length > 0) fail(`the page reported errors: ${errors.join(" | ")}`);

  // The large OBJ, opened while the mouse orbits: how the page answers
  // while its grid is built, in the worker and (on a page without
  // `Worker`) on the page.
  const triangles = 2 * QUADS * QUADS;
  // The large OBJ, made in the page (a DataTransfer holding it): Playwright's
  // setInputFiles would decode 8 MB of base64 on the page's thread, inside
  // the time measured.
  const bigFile = (p, name) =>
    p.evaluateHandle(
      ([n, fileName]) => {
        // A wavy height field of n × n quads over the unit square.
        const lines = [];
        for (let j = 0; j <= n; j++) {
          for (let i = 0; i <= n; i++) {
            const [x, y] = [i / n, j / n];
            const z = 0.08 * Math.sin(9 * x) * Math.cos(7 * y);
            lines.push(`v ${x.toFixed(5)} ${z.toFixed(5)} ${y.toFixed(5)}`);
          }
        }
        for (let j = 0; j < n; j++) {
          for (let i = 0; i < n; i++) {
            const a = j * (n + 1) + i + 1;
            lines.push(`f ${a} ${a + 1} ${a + n + 2} ${a + n + 1}`);
          }
        }
        const t = new DataTransfer();
        t.items.add(new File([lines.join("\n") + "\n"], fileName, { type: "text/plain" }));
        return t;
      },
      [QUADS, name],
    );
  const drop = async (p, handle) => {
    for (const type of ["dragenter", "dragover", "drop"]) {
      await p.dispatchEvent("#gridtrace", type, { dataTransfer: handle });
    }
  };
  const noWorkers = await browser.newPage({ viewport: { width: WIDTH, height: HEIGHT } });
  noWorkers.on("pageerror", (e) => errors.push(String(e)));
  await noWorkers.addInitScript(() => {
    delete window.Worker;
  });
  await noWorkers.goto(url);
  await noWorkers
    .waitForFunction(() => document.getElementById("gridtrace")?.getAttribute("data-final"), null, {
      timeout: PATIENCE_MS,
      polling: 100,
    })
    .catch(() => fail("the page without workers drew no frame"));
  const builders = [
    ["worker", page],
    ["page", noWorkers],
  ];
  for (const [where, p] of builders) {
    const builder = await p.evaluate(() => document.getElementById("gridtrace").getAttribute("data-builder"));
    if (builder !== where) fail(`the page says it builds on the ${builder}, not the ${where}`);
  }
  const gaps = { worker: [], page: [] };
  let workerTotal = 0;
  for (let run = 1; run <= RUNS; run++) {
    for (const [where, p] of builders) {
      const name = `heightfield-${run}.obj`;
      const file = await bigFile(p, name);
      // Every animation frame from before the upload until the scene is
      // shown: its time, whether the worker was building, the view number.
      await p.evaluate(() => {
        const c = document.getElementById("gridtrace");
        const probe = (window.__probe = { frames: [], stop: false });
        const step = (t) => {
          probe.frames.push([t, c.hasAttribute("data-building"), Number(c.getAttribute("data-submitted"))]);
          if (!probe.stop) requestAnimationFrame(step);
        };
        requestAnimationFrame(step);
      });
      await p.bringToFront();
      const t0 = await p.evaluate(() => performance.now());
      await p.mouse.move(cx, cy);
      await p.mouse.down();
      await drop(p, file);
      // Orbit until the scene is shown (or an error naming it: an error
      // left from the PNG above names the PNG).
      let shown = false;
      const opened = p
        .waitForFunction(
          (n) => {
            const c = document.getElementById("gridtrace");
            return c.getAttribute("data-scene") === n || (c.getAttribute("data-error") ?? "").includes(n);
          },
          name,
          { timeout: PATIENCE_MS, polling: 20 },
        )
        .finally(() => (shown = true));
      for (let i = 0; !shown; i++) {
        await p.mouse.move(cx + 60 * Math.sin(i / 5), cy + 20 * Math.cos(i / 7));
      }
      await opened.catch(() => fail(`the large OBJ did not open on the ${where}`));
      await p.mouse.up();
      const error = await p.evaluate(() => document.getElementById("gridtrace").getAttribute("data-error"));
      if (error?.includes(name)) fail(`the large OBJ gave an error on the ${where}: ${error}`);
      const frames = await p.evaluate((t) => {
        window.__probe.stop = true;
        const shownAt = performance.now();
        return { shownAt, frames: window.__probe.frames.filter(([f]) => f >= t && f <= shownAt), t };
      }, t0);
      const times = [frames.t, ...frames.frames.map(([f]) => f), frames.shownAt];
      let [gap, at] = [0, 0];
      for (let i = 1; i < times.length; i++) {
        if (times[i] - times[i - 1] > gap) [gap, at] = [times[i] - times[i - 1], i];
      }
      const flags = frames.frames.map(([, b]) => (b ? "B" : "-")).join("");
      console.log(`  frames (B: the worker building): ${flags}; the longest gap ends at frame ${at}, ` +
        `${(times[at - 1] - frames.t).toFixed(0)} ms after the upload began; ` +
        `the page read the answer in ${await p.evaluate(() => document.getElementById("gridtrace").getAttribute("data-answer-ms"))} ms`);
      const total = frames.shownAt - frames.t;
      const whileBuilding = frames.frames.filter(([, building]) => building);
      const views = new Set(whileBuilding.map(([, , v]) => v));
      console.log(
        `${where}: ${triangles} triangles opened in ${total.toFixed(0)} ms; ` +
          `${frames.frames.length} frames meanwhile, longest gap ${gap.toFixed(0)} ms` +
          (where === "worker"
            ? `; ${whileBuilding.length} frames and ${views.size} views while the worker built`
            : ""),
      );
      gaps[where].push(gap);
      if (where === "worker") {
        workerTotal = Math.max(workerTotal, total);
        // The structural facts: frames were drawn, and the orbit went on
        // submitting views, while the worker was building; no single
        // gap took most of the time.
        if (whileBuilding.length < 3) fail("the page drew no frames while the worker built");
        if (views.size < 2) fail("the orbit submitted no new view while the worker built");
        if (gap > total / 2) fail("one frame took most of the upload: the page waited for the build");
      }
      await settled(`the large OBJ's frame on the ${where}`);
    }
  }
  for (const [where] of builders) {
    const g = gaps[where];
    console.log(
      `longest frame gap opening ${triangles} triangles, grid built on the ${where}: ` +
        `fastest ${Math.min(...g).toFixed(0)} ms, median ${median(g).toFixed(0)} ms of ${g.length}`,
    );
  }

  // A newer upload supersedes an older one still building: the older
  // one's scene never appears.
  await drop(page, await bigFile(page, "superseded.obj"));
  await page.waitForFunction(() => document.getElementById("gridtrace").hasAttribute("data-building"), null, {
    timeout: PATIENCE_MS,
    polling: 10,
  });
  await page.setInputFiles("#gridtrace-open", { name: "newer.obj", mimeType: "text/plain", buffer: Buffer.from(TETRAHEDRON) });
  await page
    .waitForFunction(() => document.getElementById("gridtrace").getAttribute("data-scene") === "newer.obj", null, {
      timeout: PATIENCE_MS,
      polling: 50,
    })
    .catch(() => fail("the newer upload did not open"));
  // As long again as the large upload took, so that its answer would
  // have come by now if it were still coming.
  await page.waitForTimeout(1.5 * workerTotal);
  await settled("the newer upload's frame");
  if ((await attr("data-scene")) !== "newer.obj") fail("the superseded upload replaced the newer one");
  console.log("a newer upload superseded one still building");
  if (errors.length > 0) fail(`the pages reported errors: ${errors.join(" | ")}`);
  console.log(`web test passed in ${((Date.now() - start) / 1000).toFixed(1)} s`);
} finally {
  await browser.close();
}
