// Browser test of the pages `art view` writes, in headless Chromium (Debian's
// package) driven by playwright-core (npm). For each page:
//  1. it loads offline with no console errors, and WebGL2 draws;
//  2. moving a joint's slider changes pixels inside the moving part's
//     projected region (at either slider end) and nowhere else;
//  3. with --cameras: through each capture camera, after its state's button,
//     the page shows the capture's own input view (PSNR and silhouette IoU
//     over bars), and the other state's button does measurably worse;
//  4. with --screenshot PNG: a screenshot of the page.
//
// usage: node scripts/view_test.mjs --modules NODE_MODULES --chromium PATH
//          [--cameras CAPTURE_DIR] [--screenshot PNG] [--max-bytes N] PAGE
// Exit status 0 when every check passes.
import { createRequire } from "module";
import fs from "fs";
import path from "path";

const args = { pages: [] };
for (let i = 2; i < process.argv.length; i++) {
  const a = process.argv[i];
  const next = () => process.argv[++i];
  if (a === "--modules") args.modules = next();
  else if (a === "--chromium") args.chromium = next();
  else if (a === "--cameras") args.cameras = next();
  else if (a === "--screenshot") args.screenshot = next();
  else if (a === "--max-bytes") args.maxBytes = Number(next());
  else args.pages.push(a);
}
if (!args.modules || !args.chromium || args.pages.length !== 1) {
  console.error("usage: node view_test.mjs --modules NODE_MODULES --chromium PATH [--cameras DIR] [--screenshot PNG] [--max-bytes N] PAGE");
  process.exit(2);
}
const page_path = path.resolve(args.pages[0]);
const require = createRequire(path.join(path.resolve(args.modules), "noop.js"));
const { chromium } = require("playwright-core");

// Bars. Through a capture camera the page and the generator's rasteriser
// differ only in anti-aliasing (4× MSAA against 2×2 supersampling) and in
// rounding, both at silhouette and texture edges.
const MIN_PSNR = 24.0; // dB, per input view
const MIN_IOU = 0.95; // silhouette IoU, per input view
const MIN_STATE_GAIN = 1.0; // dB: right state over wrong state, mean over views
const CHANGED = 12; // a pixel "changed" when a channel moves by more than this (of 255)

const failures = [];
const check = (ok, what) => {
  console.log(`[view-test] ${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures.push(what);
};

const bytes = fs.statSync(page_path).size;
if (args.maxBytes) check(bytes <= args.maxBytes, `${path.basename(page_path)}: ${(bytes / 1e6).toFixed(2)} MB (at most ${(args.maxBytes / 1e6).toFixed(1)} MB)`);

const browser = await chromium.launch({
  executablePath: args.chromium,
  // software WebGL2 (SwiftShader): CI machines have no GPU
  args: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"],
});
try {
  const context = await browser.newContext({ viewport: { width: 1100, height: 700 }, deviceScaleFactor: 1, offline: true });
  const page = await context.newPage();
  const problems = [];
  page.on("console", (m) => { if (m.type() === "error") problems.push(`console error: ${m.text()}`); });
  page.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
  page.on("request", (r) => { if (!r.url().startsWith("file:") && !r.url().startsWith("data:")) problems.push(`network request: ${r.url()}`); });
  await page.goto("file://" + page_path);
  await page.waitForFunction(() => window.artViewer && window.artViewer.ready, null, { timeout: 30000 });
  const webgl = await page.evaluate(() => window.artViewer.error || "");
  check(!webgl, `${path.basename(page_path)}: loads and draws${webgl ? ` (${webgl})` : ""}`);
  if (webgl) throw new Error(webgl);

  // In the page: the RGBA pixels of a canvas or an image bitmap, as base64.
  await page.evaluate(() => {
    window.testRgba = (source) => {
      const t = document.createElement("canvas");
      [t.width, t.height] = [source.width, source.height];
      const x = t.getContext("2d");
      x.drawImage(source, 0, 0);
      const d = x.getImageData(0, 0, t.width, t.height).data;
      let s = "";
      for (let i = 0; i < d.length; i += 0x8000) s += String.fromCharCode(...d.subarray(i, i + 0x8000));
      return { w: t.width, h: t.height, b64: btoa(s) };
    };
  });
  const rgba = (r) => ({ w: r.w, h: r.h, data: Buffer.from(r.b64, "base64") });
  // the canvas's pixels
  const pixels = async () => rgba(await page.evaluate(() => window.testRgba(document.getElementById("view"))));
  const settle = () => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => { window.artViewer.render(); r(); })));
  const scene = await page.evaluate(() => ({
    background: window.artViewer.scene.background,
    objects: window.artViewer.scene.objects.map((o) => ({ label: o.label, parts: o.parts.map((p) => ({ motion: p.motion, values: p.values })) })),
    cameras: window.artViewer.scene.cameras,
  }));
  const bg = scene.background.map((c) => Math.round(c * 255));

  // ---- 2. a slider moves its part and nothing else ---------------------------
  const k = scene.objects[0].parts.findIndex((p) => p.motion !== "static");
  if (k < 0) {
    console.log("[view-test] (no movable part: no slider to check)");
  } else {
    await page.evaluate(() => window.artViewer.setOptions({ grid: false, axes: false, joints: false, partColors: false, camera: null }));
    const slide = async (f) => {
      await page.evaluate(([k, f]) => {
        const input = document.querySelector(`input[data-part="${k}"]`);
        input.value = String(Math.round(f * Number(input.max)));
        input.dispatchEvent(new Event("input", { bubbles: true }));
      }, [k, f]);
      await settle();
      return pixels();
    };
    const a = await slide(0), b = await slide(1);
    const only = (on) => page.evaluate(([k, on]) => {
      window.artViewer.scene.objects.forEach((o, oi) => o.parts.forEach((_, j) => window.artViewer.setVisible(oi, j, on || j === k)));
    }, [k, on]);
    await only(false);
    const ma = await slide(0), mb = await slide(1);
    await only(true);
    const { w, h } = a;
    const differs = (img, i) => Math.abs(img.data[4 * i] - bg[0]) + Math.abs(img.data[4 * i + 1] - bg[1]) + Math.abs(img.data[4 * i + 2] - bg[2]) > 0;
    const region = new Uint8Array(w * h);
    for (let i = 0; i < w * h; i++) region[i] = differs(ma, i) || differs(mb, i) ? 1 : 0;
    // one pixel of slack for anti-aliased edges
    const grown = region.slice();
    for (let y = 0; y < h; y++)
      for (let x = 0; x < w; x++)
        if (region[y * w + x])
          for (let dy = -1; dy <= 1; dy++)
            for (let dx = -1; dx <= 1; dx++) {
              const [xx, yy] = [x + dx, y + dy];
              if (xx >= 0 && yy >= 0 && xx < w && yy < h) grown[yy * w + xx] = 1;
            }
    let changed = 0, outside = 0, inside = 0;
    for (let i = 0; i < w * h; i++) {
      let d = 0;
      for (let c = 0; c < 3; c++) d = Math.max(d, Math.abs(a.data[4 * i + c] - b.data[4 * i + c]));
      if (d > CHANGED) {
        changed++;
        if (grown[i]) inside++;
        else outside++;
      }
    }
    const regionPixels = region.reduce((s, v) => s + v, 0);
    check(inside >= 100 && inside >= 0.05 * regionPixels, `slider of part ${k}: ${inside} pixels change inside its projected region (${regionPixels} pixels)`);
    check(outside === 0, `slider of part ${k}: ${outside} pixels change outside its projected region`);
  }

  // ---- 3. the capture's cameras and state buttons --------------------------------
  if (args.cameras) {
    const transforms = JSON.parse(fs.readFileSync(path.join(args.cameras, "transforms.json"), "utf8"));
    check(scene.cameras.length === transforms.frames.length, `the page has the capture's ${transforms.frames.length} cameras (${scene.cameras.length})`);
    const states = Math.max(...scene.objects[0].parts.map((p) => p.values.length));
    await page.evaluate(() => window.artViewer.setOptions({ grid: false, axes: false, joints: false, partColors: false }));
    // a PNG of the capture, decoded by the browser as it is stored
    const decode = async (file) => rgba(await page.evaluate(async (b64) => {
      const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
      const options = { colorSpaceConversion: "none", premultiplyAlpha: "none" };
      return window.testRgba(await createImageBitmap(new Blob([bytes], { type: "image/png" }), options));
    }, fs.readFileSync(path.join(args.cameras, file)).toString("base64")));
    const score = (img, truth, mask) => {
      let se = 0, inter = 0, union = 0;
      const n = truth.w * truth.h;
      for (let i = 0; i < n; i++) {
        for (let c = 0; c < 3; c++) se += ((img.data[4 * i + c] - truth.data[4 * i + c]) / 255) ** 2;
        const drawn = Math.abs(img.data[4 * i] - bg[0]) + Math.abs(img.data[4 * i + 1] - bg[1]) + Math.abs(img.data[4 * i + 2] - bg[2]) > 24;
        const object = mask ? mask.data[4 * i] > 127 : drawn;
        inter += drawn && object ? 1 : 0;
        union += drawn || object ? 1 : 0;
      }
      return { psnr: -10 * Math.log10(Math.max(se / (3 * n), 1e-10)), iou: union ? inter / union : 1 };
    };
    let right = 0, wrong = 0, worst = { psnr: Infinity, iou: Infinity };
    for (let i = 0; i < transforms.frames.length; i++) {
      const f = transforms.frames[i];
      const t = f.state || 0;
      const truth = await decode(f.file_path);
      const mask = f.mask_path ? await decode(f.mask_path) : null;
      await page.click(`[data-camera="${i}"]`);
      await page.click(`[data-state="${t}"]`);
      await settle();
      const img = await pixels();
      if (img.w !== truth.w || img.h !== truth.h) {
        check(false, `camera ${i}: the page draws ${img.w}×${img.h}, the input view is ${truth.w}×${truth.h}`);
        continue;
      }
      const s = score(img, truth, mask);
      worst = { psnr: Math.min(worst.psnr, s.psnr), iou: Math.min(worst.iou, s.iou) };
      right += s.psnr;
      if (states > 1) {
        await page.click(`[data-state="${(t + 1) % states}"]`);
        await settle();
        wrong += score(await pixels(), truth, mask).psnr;
      }
    }
    const n = transforms.frames.length;
    check(worst.psnr >= MIN_PSNR, `through the capture's cameras: the input views are reproduced, worst PSNR ${worst.psnr.toFixed(2)} dB (at least ${MIN_PSNR})`);
    check(worst.iou >= MIN_IOU, `through the capture's cameras: worst silhouette IoU ${worst.iou.toFixed(3)} (at least ${MIN_IOU})`);
    if (states > 1) {
      const gain = (right - wrong) / n;
      check(gain >= MIN_STATE_GAIN, `state buttons: the right state is ${gain.toFixed(2)} dB closer to the input views than the wrong one (at least ${MIN_STATE_GAIN})`);
    }
    await page.evaluate(() => window.artViewer.orbit());
  }

  // ---- 4. the picture --------------------------------------------------------------
  if (args.screenshot) {
    await page.evaluate(() => {
      window.artViewer.setOptions({ grid: true, axes: true, joints: true, partColors: false, camera: null });
      window.artViewer.setState(window.artViewer.scene.objects[0].state_count > 1 ? 1 : 0);
    });
    await settle();
    await page.screenshot({ path: args.screenshot });
    console.log(`[view-test] wrote ${args.screenshot}`);
  }
  check(problems.length === 0, `no console errors, page errors or network requests${problems.length ? ": " + problems.slice(0, 3).join("; ") : ""}`);
} finally {
  await browser.close();
}
if (failures.length) {
  console.error(`[view-test] ${failures.length} check(s) failed`);
  process.exit(1);
}
