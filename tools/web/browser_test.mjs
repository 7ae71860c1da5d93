// Drives Debian's chromium (headless, WebGL2 through SwiftShader) through flashmat's web app
// against a running flashmat-server, as a user would: enter the API key when asked, upload a
// JPEG and a HEIC photo through the capture page, wait for the maps, move the light over the
// viewer with the mouse and with a finger (phone viewport), open the gallery, and check that a
// bad file shows the API's problem. Compares the viewer's frames with the server's render.png
// for three lights. Prints one JSON object of findings on stdout; tests/service/web_test.cpp
// asserts on it. Exits 1 only when the run itself breaks (a step timed out, the page threw).
//
// usage: node browser_test.mjs --base URL --key KEY --photo JPG --heic HEIC --junk FILE
//                              [--screenshots DIR] [--chromium PATH]
import puppeteer from 'puppeteer-core';
import { mkdirSync } from 'node:fs';
import path from 'node:path';

const args = Object.fromEntries(
  process.argv.slice(2).reduce((acc, a, i, all) => (a.startsWith('--') ? acc.concat([[a.slice(2), all[i + 1]]]) : acc), []));
for (const need of ['base', 'key', 'photo', 'heic', 'junk'])
  if (!args[need]) {
    console.error('browser_test: --' + need + ' is required');
    process.exit(2);
  }
const base = args.base.replace(/\/$/, '');
const shots = args.screenshots || null;
if (shots) mkdirSync(shots, { recursive: true });
const STEP_MS = 120000;

const LIGHTS = [[0, 0, 1 / Math.tan((25 * Math.PI) / 180)], [-3, 0, 0.8], [0.7, -0.5, 1.5]];
const findings = { console_errors: [], key_in_url: [], captures: {}, rmse: [], drag: {}, phone: {} };

const browser = await puppeteer.launch({
  executablePath: args.chromium || process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
         '--ignore-gpu-blocklist', '--no-first-run', '--disable-extensions'],
});

async function newPage(viewport) {
  const page = await browser.newPage();
  await page.setViewport(viewport);
  page.setDefaultTimeout(STEP_MS);
  page.on('console', (m) => { if (m.type() === 'error') findings.console_errors.push(m.text()); });
  page.on('pageerror', (e) => findings.console_errors.push('pageerror: ' + e.message));
  page.on('request', (r) => { if (r.url().includes(args.key)) findings.key_in_url.push(r.url()); });
  return page;
}

async function shot(page, name, fullPage = true) {
  if (shots) await page.screenshot({ path: path.join(shots, name), fullPage });
}

// Uploads `file` through the capture page, with the options' selects set (id -> value);
// answers the key dialog if it opens. -> capture id.
async function capture(page, file, screenshot, options = {}) {
  await page.goto(base + '/app#/capture', { waitUntil: 'load' });
  const input = await page.waitForSelector('#photo');
  await input.uploadFile(file);
  await page.waitForFunction(() => !document.querySelector('#upload').disabled);
  for (const [id, value] of Object.entries(options)) await page.select('#' + id, value);
  if (screenshot) await shot(page, screenshot);
  await page.click('#upload');
  // Either the dialog asks for the key (first upload on a keyed server) or the upload runs.
  const asked = await page.waitForFunction(
    () => document.querySelector('#key-dialog').open || location.hash.startsWith('#/captures/') ||
          document.querySelector('#capture-status .problem'), { timeout: STEP_MS });
  if (await page.evaluate(() => document.querySelector('#key-dialog').open)) {
    findings.key_dialog_shown = true;
    await page.type('#key-input', args.key);
    await page.click('#key-save');
  }
  void asked;
  const outcome = await page.waitForFunction(() => {
    if (location.hash.startsWith('#/captures/')) return { id: location.hash.split('/')[2] };
    const problem = document.querySelector('#capture-status .problem');
    return problem ? { problem: problem.textContent } : null;
  });
  const { id, problem } = await outcome.jsonValue();
  if (problem) throw new Error('upload of ' + file + ' failed: ' + problem);
  return id;
}

// The viewer's frame and the server's render.png for one light, at the maps' own size.
function compareWithServer(page, light) {
  return page.evaluate(async (light) => {
    const v = window.flashmat.viewer;
    const canvas = v.canvas;
    const keep = [canvas.width, canvas.height, v.tiles, v.light, v.intensity];
    canvas.width = v.mapWidth;
    canvas.height = v.mapHeight;
    v.tiles = 1;
    v.light = light;
    v.intensity = null;
    v.draw();
    const mine = v.readPixels();
    const id = location.hash.split('/')[2];
    const response = await fetch('/v1/captures/' + id + '/render.png?light=' + light.join(','), {
      headers: { Authorization: 'Bearer ' + localStorage.getItem('flashmat.api-key') },
    });
    if (!response.ok) throw new Error('render.png answered ' + response.status);
    const bitmap = await createImageBitmap(await response.blob(), { colorSpaceConversion: 'none', premultiplyAlpha: 'none' });
    const off = new OffscreenCanvas(bitmap.width, bitmap.height);
    const ctx = off.getContext('2d', { colorSpace: 'srgb' });
    ctx.drawImage(bitmap, 0, 0);
    const theirs = ctx.getImageData(0, 0, bitmap.width, bitmap.height).data;
    [canvas.width, canvas.height, v.tiles, v.light, v.intensity] = keep;
    v.draw();
    if (bitmap.width !== mine.width || bitmap.height !== mine.height)
      return { light, error: 'size ' + mine.width + 'x' + mine.height + ' vs ' + bitmap.width + 'x' + bitmap.height };
    let sum = 0, max = 0, n = 0, meanMine = 0;
    for (let i = 0; i < theirs.length; i += 4)
      for (let c = 0; c < 3; ++c) {
        const d = (mine.data[i + c] - theirs[i + c]) / 255;
        sum += d * d;
        max = Math.max(max, Math.abs(d));
        meanMine += mine.data[i + c] / 255;
        n += 1;
      }
    return { light, rmse: Math.sqrt(sum / n), max_abs: max, mean: meanMine / n };
  }, light);
}

// Mean absolute difference between two frames of the same size.
function frameDifference(a, b) {
  let s = 0;
  for (let i = 0; i < a.length; ++i) s += Math.abs(a[i] - b[i]);
  return s / a.length / 255;
}

async function readFrame(page) {
  return page.evaluate(() => Array.from(window.flashmat.viewer.readPixels().data));
}

async function waitForViewer(page) {
  await page.waitForFunction(() => window.flashmat && window.flashmat.viewer && window.flashmat.firstFrameMs !== null);
}

try {
  // ---- Desktop: key, upload, viewer ----
  const desk = await newPage({ width: 1280, height: 900 });
  const root = await desk.goto(base + '/', { waitUntil: 'load' });
  findings.root_redirects_to = new URL(root.url()).pathname;
  const id = await capture(desk, args.photo, 'web-capture.png');
  findings.captures.jpeg = id;
  findings.key_stored = (await desk.evaluate(() => localStorage.getItem('flashmat.api-key'))) === args.key;
  await waitForViewer(desk);
  await desk.waitForFunction(() => {
    const imgs = [...document.querySelectorAll('.maps img')];
    return imgs.length === 7 && imgs.every((i) => i.complete && i.naturalWidth > 0);
  });
  findings.maps_shown = await desk.$$eval('.maps img', (imgs) => imgs.map((i) => i.id));

  // The light follows the mouse.
  const box = await (await desk.$('#viewer')).boundingBox();
  await desk.mouse.move(box.x + box.width * 0.2, box.y + box.height * 0.2);
  await desk.evaluate(() => new Promise(requestAnimationFrame));
  const first = await readFrame(desk);
  const lightA = await desk.evaluate(() => window.flashmat.viewer.light);
  await desk.mouse.move(box.x + box.width * 0.8, box.y + box.height * 0.7);
  await desk.evaluate(() => new Promise(requestAnimationFrame));
  const second = await readFrame(desk);
  const lightB = await desk.evaluate(() => window.flashmat.viewer.light);
  findings.drag = { light_a: lightA, light_b: lightB, mean_abs_change: frameDifference(first, second) };
  await shot(desk, 'web-material.png');

  for (const light of LIGHTS) findings.rmse.push(await compareWithServer(desk, light));

  // Exports: what each button asks the API for and the name it saves under, 8 and 16 bits.
  // Saving is stubbed (anchor clicks recorded), the requests are real.
  await desk.evaluate(() => {
    window.savedAs = [];
    HTMLAnchorElement.prototype.click = function () { window.savedAs.push(this.download); };
  });
  const exportRequests = [];
  const onExport = (r) => { if (r.url().includes('/export?')) exportRequests.push({ url: r.url(), status: r.status(), type: r.headers()['content-type'] }); };
  desk.on('response', onExport);
  const saveOne = async () => {
    const count = await desk.evaluate(() => window.savedAs.length);
    await desk.click('button[data-export="unreal"]');
    await desk.waitForFunction((n) => window.savedAs.length > n, { timeout: 60000 }, count);
  };
  await saveOne();
  await desk.click('#export-16bit');
  await saveOne();
  desk.off('response', onExport);
  findings.exports = { saved_as: await desk.evaluate(() => window.savedAs),
    requests: exportRequests.map((r) => ({ query: new URL(r.url).search, status: r.status, type: r.type })) };

  // Tiled plane.
  await desk.select('#tiles', '3');
  await desk.evaluate(() => new Promise(requestAnimationFrame));
  findings.tiles = await desk.evaluate(() => window.flashmat.viewer.tiles);

  // Page load to first relit frame, on a fresh load of the material page.
  const timing = await newPage({ width: 1280, height: 900 });
  await timing.evaluateOnNewDocument((key) => localStorage.setItem('flashmat.api-key', key), args.key);
  await timing.goto(base + '/app#/captures/' + id, { waitUntil: 'load' });
  await waitForViewer(timing);
  findings.first_frame_ms = await timing.evaluate(() => window.flashmat.firstFrameMs);
  await timing.close();

  // HEIC through the same page.
  // HEIC with refinement asked for: the material page says what it did.
  findings.captures.heic = await capture(desk, args.heic, null, { refine: '28' });
  await waitForViewer(desk);
  findings.refinement_text = await desk.evaluate(
    () => document.querySelector('#refinement')?.textContent ?? null);

  // Errors as the API's problem details say them.
  await desk.goto(base + '/app#/capture', { waitUntil: 'load' });
  await (await desk.waitForSelector('#photo')).uploadFile(args.junk);
  await desk.waitForFunction(() => !document.querySelector('#upload').disabled);
  await desk.click('#upload');
  await desk.waitForSelector('#capture-status .problem');
  findings.junk_problem = await desk.$eval('#capture-status .problem', (el) => el.textContent);
  await shot(desk, 'web-error.png');
  // The browser reports every 4xx as a console error: the 401 that opened the key dialog and
  // the 415 of the junk upload are expected; anything else is not.
  findings.console_errors = findings.console_errors.filter((e) => !/status of (401|415)/.test(e));

  // Gallery, newest first.
  await desk.goto(base + '/app#/gallery', { waitUntil: 'load' });
  await desk.waitForSelector('.card');
  await desk.waitForFunction(() => [...document.querySelectorAll('.card img')].length >= 2);
  findings.gallery_ids = await desk.$$eval('.card', (cards) => cards.map((c) => c.dataset.id));
  findings.gallery_names = await desk.$$eval('.card .name', (names) => names.map((n) => n.textContent));
  await shot(desk, 'web-gallery.png');
  // Paging, one capture a page: Older, then Newest again.
  await desk.goto(base + '/app#/gallery?limit=1', { waitUntil: 'load' });
  await desk.waitForSelector('.card');
  const firstPage = await desk.$$eval('.card', (cards) => cards.map((c) => c.dataset.id));
  await desk.click('#older');
  await desk.waitForFunction((first) => {
    const cards = [...document.querySelectorAll('.card')];
    return cards.length === 1 && cards[0].dataset.id !== first && document.querySelector('#newest');
  }, {}, firstPage[0]);
  const secondPage = await desk.$$eval('.card', (cards) => cards.map((c) => c.dataset.id));
  findings.gallery_pages = [firstPage, secondPage];

  // ---- Phone: a touch screen, a narrow viewport ----
  const phone = await newPage({ width: 390, height: 844, deviceScaleFactor: 2, isMobile: true, hasTouch: true });
  await phone.evaluateOnNewDocument((key) => localStorage.setItem('flashmat.api-key', key), args.key);
  await phone.goto(base + '/app#/capture', { waitUntil: 'load' });
  findings.phone.capture_input = await phone.$eval('#photo', (i) => ({ accept: i.accept, capture: i.getAttribute('capture') }));
  findings.phone.horizontal_overflow = await phone.evaluate(() => document.documentElement.scrollWidth > window.innerWidth);
  await shot(phone, 'web-phone-capture.png', false);
  await phone.goto(base + '/app#/captures/' + id, { waitUntil: 'load' });
  await waitForViewer(phone);
  const pbox = await (await phone.$('#viewer')).boundingBox();
  const before = await readFrame(phone);
  await phone.touchscreen.tap(pbox.x + pbox.width * 0.85, pbox.y + pbox.height * 0.15);
  await phone.evaluate(() => new Promise(requestAnimationFrame));
  const after = await readFrame(phone);
  findings.phone.tap_light = await phone.evaluate(() => window.flashmat.viewer.light);
  findings.phone.tap_change = frameDifference(before, after);
  findings.phone.horizontal_overflow_material = await phone.evaluate(() => document.documentElement.scrollWidth > window.innerWidth);
  await shot(phone, 'web-phone-material.png', false);
  findings.ok = true;
} catch (e) {
  findings.ok = false;
  findings.error = String(e && e.stack || e);
}
await browser.close();
console.log(JSON.stringify(findings));
process.exit(findings.ok ? 0 : 1);
