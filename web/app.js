// flashmat's web app: capture (upload a flash photo), gallery (the tenant's captures) and
// material (maps with height and AO, downloads, exports and the relighting viewer) pages over the REST API
// (proto/openapi.yaml), served by flashmat-server at /app. Plain ES modules, no build
// step and nothing fetched from elsewhere.
//
// API keys: on a keyed server the first 401 opens a dialog; the key is kept in localStorage
// and sent only as "Authorization: Bearer", so images and downloads are fetched as blobs
// rather than linked by URL. Errors are shown as the API's problem details say them.
import { RelightViewer, loadMapBitmap, CAPTURE_DISTANCE } from './viewer.js';

const KEY_STORAGE = 'flashmat.api-key';
const MAPS = ['normal', 'diffuse', 'roughness', 'specular'];
const POLL_MS = 700;
const POLL_LIMIT_MS = 15 * 60 * 1000;
const PAGE_SIZE = 12;

// ---- DOM helpers ---------------------------------------------------------------------------

function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith('on')) el.addEventListener(k.slice(2), v);
    else if (k === 'class') el.className = v;
    else el.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat()) if (c !== null && c !== undefined) el.append(c);
  return el;
}

// Object URLs made for the current page, revoked when the page changes.
let pageUrls = [];
function blobUrl(blob) {
  const url = URL.createObjectURL(blob);
  pageUrls.push(url);
  return url;
}

// ---- API -------------------------------------------------------------------------------------

export class ApiProblem extends Error {
  constructor(problem) {
    super(problem.detail || problem.title || 'request failed');
    this.problem = problem;
  }
}

function apiKey() {
  return localStorage.getItem(KEY_STORAGE) || '';
}

function authHeaders() {
  const key = apiKey();
  return key ? { Authorization: 'Bearer ' + key } : {};
}

async function problemOf(response) {
  let p = null;
  try {
    p = await response.json();
  } catch (_) {
    p = null;
  }
  if (!p || typeof p !== 'object')
    p = { title: response.statusText || 'Error', status: response.status,
          detail: 'the server answered ' + response.status };
  return new ApiProblem(p);
}

// fetch() with the key; a 401 asks for a key once and retries. Throws ApiProblem.
async function api(path, options = {}) {
  for (let attempt = 0; ; ++attempt) {
    let response;
    try {
      response = await fetch(path, { ...options, headers: { ...authHeaders(), ...(options.headers || {}) } });
    } catch (e) {
      throw new ApiProblem({ title: 'Network error', detail: 'the server could not be reached (' + e.message + ')' });
    }
    if (response.status === 401 && attempt === 0) {
      const problem = await problemOf(response);
      await askForKey(problem.problem.detail);
      continue;
    }
    if (!response.ok) throw await problemOf(response);
    return response;
  }
}

async function apiJson(path, options) {
  return (await api(path, options)).json();
}

async function apiBlob(path) {
  return (await api(path)).blob();
}

// ---- The key dialog ---------------------------------------------------------------------------

let keyWaiters = [];
function askForKey(reason) {
  const dialog = document.getElementById('key-dialog');
  const error = document.getElementById('key-error');
  error.hidden = !reason;
  error.textContent = reason || '';
  document.getElementById('key-input').value = '';
  if (!dialog.open) {
    dialog.returnValue = '';
    dialog.showModal();
  }
  return new Promise((resolve, reject) => keyWaiters.push({ resolve, reject }));
}

function setUpKeyDialog() {
  const dialog = document.getElementById('key-dialog');
  document.getElementById('key-button').addEventListener('click', () => askForKey('').catch(() => {}));
  document.getElementById('key-forget').addEventListener('click', () => {
    localStorage.removeItem(KEY_STORAGE);
    dialog.close('forget');
  });
  dialog.addEventListener('close', () => {
    const saved = dialog.returnValue === 'save';
    if (saved) localStorage.setItem(KEY_STORAGE, document.getElementById('key-input').value.trim());
    const waiters = keyWaiters;
    keyWaiters = [];
    for (const w of waiters)
      saved ? w.resolve() : w.reject(new ApiProblem({ title: 'Unauthorized', detail: 'an API key is needed' }));
  });
}

// ---- Shared pieces ----------------------------------------------------------------------------

function problemBox(error) {
  const p = error instanceof ApiProblem ? error.problem : { title: 'Error', detail: String(error.message || error) };
  return h('div', { class: 'problem', role: 'alert' },
    h('strong', {}, p.title || 'Error'), p.status ? ' (' + p.status + ')' : '',
    h('p', {}, p.detail || ''),
    p.parameter ? h('p', { class: 'muted' }, 'parameter: ' + p.parameter) : null,
    p.request_id ? h('p', { class: 'muted' }, 'request id: ' + p.request_id) : null);
}

function stateBadge(state) {
  return h('span', { class: 'badge ' + state }, state);
}

function when(iso) {
  const d = new Date(iso);
  return isNaN(d) ? iso : d.toLocaleString();
}

function sleep(ms) {
  return new Promise((r) => setTimeout(r, ms));
}

// Saves what `path` answers under `name` (an anchor with a blob URL: the key stays in headers).
async function download(path, name, status) {
  try {
    status.textContent = 'Downloading ' + name + '...';
    const url = blobUrl(await apiBlob(path));
    const a = h('a', { href: url, download: name });
    document.body.append(a);
    a.click();
    a.remove();
    status.textContent = '';
  } catch (e) {
    status.replaceChildren(problemBox(e));
  }
}

// ---- Capture page ------------------------------------------------------------------------------

function capturePage(main, route) {
  let chosen = null;
  const preview = h('img', { class: 'chosen', alt: '', hidden: true });
  const fileInput = h('input', { type: 'file', id: 'photo', accept: 'image/*,.heic,.heif', capture: 'environment' });
  const dropLabel = h('span', {}, 'Choose or take a photo, or drop one here');
  const drop = h('label', { class: 'drop', for: 'photo' }, dropLabel, preview);
  const fov = h('input', { type: 'number', id: 'fov', min: '1', max: '179', step: 'any', placeholder: 'from the photo' });
  const resolution = h('select', { id: 'resolution' }, h('option', { value: '' }, 'default (256)'),
    ...[256, 512, 1024, 2048].map((n) => h('option', { value: String(n) }, String(n))));
  const symmetries = h('select', { id: 'symmetries' }, h('option', { value: '' }, 'server default'),
    ...[1, 2, 4, 8].map((n) => h('option', { value: String(n) }, String(n))));
  const tileable = h('input', { type: 'checkbox', id: 'tileable' });
  // The API's refine: renders the capture may spend checking a metal read against a glossy
  // dielectric (experimental, off by default).
  const refine = h('select', { id: 'refine' }, h('option', { value: '' }, 'off'),
    h('option', { value: '28' }, 'on (28 renders)'), h('option', { value: '64' }, 'thorough (64 renders)'));
  const submit = h('button', { type: 'submit', id: 'upload', disabled: true }, 'Capture');
  const progress = h('progress', { id: 'upload-progress', max: '1', value: '0', hidden: true });
  const status = h('div', { id: 'capture-status', class: 'status' });

  function choose(file) {
    if (!file) return;
    chosen = file;
    dropLabel.textContent = file.name + ' (' + Math.round(file.size / 1024) + ' KB)';
    submit.disabled = false;
    status.replaceChildren();
    // Browsers cannot show HEIC; the server can decode it.
    if (/image\/(jpeg|png|webp)/.test(file.type)) {
      preview.src = blobUrl(file);
      preview.hidden = false;
    } else {
      preview.hidden = true;
    }
  }
  fileInput.addEventListener('change', () => choose(fileInput.files[0]));
  drop.addEventListener('dragover', (e) => { e.preventDefault(); drop.classList.add('over'); });
  drop.addEventListener('dragleave', () => drop.classList.remove('over'));
  drop.addEventListener('drop', (e) => {
    e.preventDefault();
    drop.classList.remove('over');
    choose(e.dataTransfer.files[0]);
  });

  const form = h('form', { id: 'capture-form', onsubmit: (e) => { e.preventDefault(); upload(); } },
    drop, fileInput,
    h('fieldset', {}, h('legend', {}, 'Options'),
      h('label', {}, 'Field of view (degrees) ', fov),
      h('label', {}, 'Resolution ', resolution),
      h('label', {}, 'Symmetries ', symmetries),
      h('label', { class: 'check' }, tileable, ' Tileable (seamless maps)'),
      h('label', {}, 'Refine against the photo (experimental) ', refine)),
    submit, progress, status);

  async function upload() {
    if (!chosen) return;
    const query = new URLSearchParams();
    if (fov.value) query.set('fov_degrees', fov.value);
    if (resolution.value) query.set('resolution', resolution.value);
    if (symmetries.value) query.set('symmetries', symmetries.value);
    if (tileable.checked) query.set('tileable', 'true');
    if (refine.value) query.set('refine', refine.value);
    const name = labelFor(chosen.name);
    if (name) query.set('name', name);
    submit.disabled = true;
    status.replaceChildren(h('span', {}, 'Uploading...'));
    try {
      const capture = await send('/v1/captures' + (query.size ? '?' + query : ''), chosen, progress);
      await follow(capture.id, status, route);
    } catch (e) {
      status.replaceChildren(problemBox(e));
    } finally {
      submit.disabled = false;
      progress.hidden = true;
    }
  }

  main.replaceChildren(h('section', { class: 'capture' },
    h('h1', {}, 'New capture'),
    h('p', {}, 'One flash photo of a flat material becomes normal, diffuse, roughness and specular maps.'),
    form, guide()));
}

// A file name as a capture name: the API takes 1-200 bytes of UTF-8 without controls.
function labelFor(fileName) {
  let name = (fileName || '').replace(/[\u0000-\u001f\u007f-\u009f]/g, ' ').trim();
  const bytes = new TextEncoder();
  while (bytes.encode(name).length > 200) name = Array.from(name).slice(0, -1).join('');
  return name;
}

function guide() {
  return h('details', { class: 'guide', open: true }, h('summary', {}, 'How to take the photo'),
    h('ol', {},
      h('li', {}, 'Turn the flash on and the room lights down: the flash should be the only strong light.'),
      h('li', {}, 'Hold the phone parallel to the material, 20-40 cm away, so the material fills the frame.'),
      h('li', {}, 'Keep the flash highlight near the centre; avoid shadows of the phone or your hand.'),
      h('li', {}, 'Flat materials work best: wood, leather, tiles, fabric, stone, metal sheets.'),
      h('li', {}, 'JPEG, PNG and HEIC (the iPhone default) are all accepted; the photo is cropped to the centre.')));
}

// POST the photo with upload progress (fetch has none); 401 asks for a key once.
function send(path, file, progress, retried = false) {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open('POST', path);
    for (const [k, v] of Object.entries(authHeaders())) xhr.setRequestHeader(k, v);
    xhr.setRequestHeader('Content-Type', file.type || 'application/octet-stream');
    progress.hidden = false;
    progress.value = 0;
    xhr.upload.onprogress = (e) => { if (e.lengthComputable) progress.value = e.loaded / e.total; };
    xhr.onerror = () => reject(new ApiProblem({ title: 'Network error', detail: 'the upload did not reach the server' }));
    xhr.onload = () => {
      let body = null;
      try { body = JSON.parse(xhr.responseText); } catch (_) { body = null; }
      if (xhr.status === 401 && !retried) {
        askForKey(body && body.detail).then(() => send(path, file, progress, true)).then(resolve, reject);
      } else if (xhr.status >= 200 && xhr.status < 300 && body) {
        resolve(body);
      } else {
        reject(new ApiProblem(body || { title: 'Error', status: xhr.status, detail: 'the server answered ' + xhr.status }));
      }
    };
    xhr.send(file);
  });
}

// Polls a capture until it is done or failed, showing its state; then opens its page.
async function follow(id, status, route) {
  const started = Date.now();
  while (Date.now() - started < POLL_LIMIT_MS) {
    if (route.stale()) return;
    const c = await apiJson('/v1/captures/' + id);
    const line = h('p', {}, 'Capture ', h('code', {}, id), ': ', stateBadge(c.state));
    if (c.state === 'done') {
      status.replaceChildren(line);
      location.hash = '#/captures/' + id;
      return;
    }
    if (c.state === 'failed') {
      status.replaceChildren(line, problemBox(new ApiProblem(c.error || { title: 'Capture failed' })));
      return;
    }
    status.replaceChildren(line, h('p', { class: 'muted' },
      c.state === 'queued' ? 'Waiting for a worker...' : 'Computing the maps...'));
    await sleep(POLL_MS);
  }
  status.replaceChildren(h('p', {}, 'Still not finished; see the gallery later.'));
}

// ---- Gallery -----------------------------------------------------------------------------------

async function galleryPage(main, route) {
  const cursor = route.query.get('cursor');
  const limit = Math.min(100, Math.max(1, Number(route.query.get('limit')) || PAGE_SIZE));
  const page = (c) => '#/gallery?' + new URLSearchParams(Object.assign(
    limit !== PAGE_SIZE ? { limit: String(limit) } : {}, c ? { cursor: c } : {}));
  const grid = h('div', { class: 'grid', id: 'gallery' });
  const pager = h('div', { class: 'pager' });
  main.replaceChildren(h('section', {}, h('h1', {}, 'Captures'), grid, pager));
  let list;
  try {
    list = await apiJson('/v1/captures?limit=' + limit + (cursor ? '&cursor=' + encodeURIComponent(cursor) : ''));
  } catch (e) {
    grid.replaceChildren(problemBox(e));
    return;
  }
  if (route.stale()) return;
  if (!list.items.length)
    grid.replaceChildren(h('p', {}, 'No captures yet. ', h('a', { href: '#/capture' }, 'Make one.')));
  for (const c of list.items) {
    const thumb = h('div', { class: 'thumb' }, stateBadge(c.state));
    grid.append(h('a', { class: 'card', href: '#/captures/' + c.id, 'data-id': c.id }, thumb,
      h('div', { class: 'label' }, h('strong', { class: 'name' }, c.params.name || c.id),
        h('span', {}, when(c.created_at)),
        h('span', { class: 'muted' }, (c.photo && c.photo.width ? c.photo.width + 'x' + c.photo.height + ' ' : '') +
          (c.photo && c.photo.format ? c.photo.format : '')))));
    if (c.state === 'done' && c.links.render_flash) {
      apiBlob(c.links.render_flash).then((b) => {
        if (!route.stale()) thumb.prepend(h('img', { src: blobUrl(b), alt: 'capture ' + c.id, loading: 'lazy' }));
      }).catch(() => {});
    }
  }
  if (cursor) pager.append(h('a', { href: page(null), class: 'button', id: 'newest' }, 'Newest'));
  if (list.next_cursor)
    pager.append(h('a', { href: page(list.next_cursor), class: 'button', id: 'older' }, 'Older'));
}

// ---- Material page -------------------------------------------------------------------------------

// What the capture-time refinement did, in words.
function refinementText(r) {
  if (r.dielectric && r.finish_roughness !== undefined)
    return 'Refined against the photo: re-read as a dielectric finish, roughness ' +
      r.finish_roughness.toFixed(2) + ' (' + r.renders + ' renders).';
  if (r.questioned && r.finish_roughness !== undefined && r.network_score !== undefined &&
      r.dielectric_score !== undefined)
    return 'Refined against the photo: the network\'s maps were kept; the best dielectric finish ' +
      '(roughness ' + r.finish_roughness.toFixed(2) + ') implies a less even diffuse (' +
      r.dielectric_score.toFixed(3) + ' against ' + r.network_score.toFixed(3) + ', ' + r.renders +
      ' renders).';
  if (r.questioned)
    return 'Refined against the photo: the network\'s maps implied a more even diffuse than a dielectric finish and were kept (' +
      r.renders + ' renders).';
  return 'Refined against the photo: nothing to question, the network\'s maps were kept.';
}

async function materialPage(main, route, id) {
  const status = h('div', { class: 'status' });
  main.replaceChildren(h('section', {}, h('h1', {}, 'Material'), status));
  let c;
  try {
    c = await apiJson('/v1/captures/' + id);
    while (c.state === 'queued' || c.state === 'running') {
      status.replaceChildren(h('p', {}, stateBadge(c.state), ' waiting for the maps...'));
      await sleep(POLL_MS);
      if (route.stale()) return;
      c = await apiJson('/v1/captures/' + id);
    }
  } catch (e) {
    status.replaceChildren(problemBox(e));
    return;
  }
  if (route.stale()) return;
  if (c.state === 'failed') {
    status.replaceChildren(h('p', {}, stateBadge('failed')), problemBox(new ApiProblem(c.error || { title: 'Capture failed' })));
    return;
  }
  status.replaceChildren();

  const canvas = h('canvas', { id: 'viewer', width: '512', height: '512', 'aria-label': 'relit material; move the pointer to move the light' });
  const tiles = h('select', { id: 'tiles' }, ...[1, 2, 3, 4].map((n) => h('option', { value: String(n) }, n + 'x' + n)));
  const height = h('input', { type: 'range', id: 'light-height', min: '0.3', max: '4', step: '0.05', value: String(CAPTURE_DISTANCE.toFixed(2)) });
  const reset = h('button', { type: 'button', id: 'flash-light' }, 'Back to the flash');
  const downloads = h('div', { class: 'status', id: 'download-status' });
  const maps = h('div', { class: 'maps' });
  const links = c.links;
  // The PNG-set exports at 16 bits per channel (the API's bits=16; glb stays 8-bit).
  const deep = h('input', { type: 'checkbox', id: 'export-16bit' });
  const pngSet = (f) => deep.checked
    ? [links['export_' + f] + '&bits=16', id + '-' + f + '-16bit.zip']
    : [links['export_' + f], id + '-' + f + '.zip'];
  const actions = h('div', { class: 'actions' },
    h('button', { type: 'button', onclick: () => download(links.zip, id + '-maps.zip', downloads) }, 'Maps (zip)'),
    links.export_glb ? h('button', { type: 'button', onclick: () => download(links.export_glb, id + '.glb', downloads) }, 'glTF (glb)') : null,
    ...[['mtlx', 'MaterialX'], ['unreal', 'Unreal'], ['unity', 'Unity'], ['blender', 'Blender']]
      .filter(([f]) => links['export_' + f])
      .map(([f, label]) => h('button', { type: 'button', 'data-export': f,
        onclick: () => download(...pngSet(f), downloads) }, label + ' (zip)')),
    h('label', { class: 'check' }, deep, ' 16-bit PNGs'),
    h('button', { type: 'button', class: 'danger', onclick: () => remove(id, downloads) }, 'Delete'));

  main.replaceChildren(h('section', { class: 'material' },
    h('h1', {}, c.params.name || 'Material', ' ', h('code', {}, id)),
    h('p', { class: 'muted' }, 'Captured ' + when(c.created_at) + (c.model ? ' with ' + c.model : '')),
    c.refinement ? h('p', { class: 'muted', id: 'refinement' }, refinementText(c.refinement)) : null,
    h('div', { class: 'viewer-box' }, canvas,
      h('div', { class: 'controls' },
        h('label', {}, 'Tiles ', tiles), h('label', {}, 'Light height ', height), reset,
        h('p', { class: 'muted' }, 'Move the pointer or a finger over the material to move the light.'))),
    actions, downloads, h('h2', {}, 'Maps'), maps));

  // Maps: shown as images (from blobs), and the same bytes feed the viewer.
  let blobs;
  try {
    blobs = Object.fromEntries(await Promise.all(MAPS.map(async (m) => [m, await apiBlob(links[m])])));
  } catch (e) {
    status.replaceChildren(problemBox(e));
    main.prepend(status);
    return;
  }
  if (route.stale()) return;
  const figures = [['input', links.input]].concat(MAPS.map((m) => [m, links[m]]),
    ['height', 'ao'].filter((m) => links[m]).map((m) => [m, links[m]]));
  for (const [name, path] of figures) {
    const img = h('img', { alt: name + ' map', id: 'map-' + name });
    if (blobs[name]) img.src = blobUrl(blobs[name]);
    else apiBlob(path).then((b) => { img.src = blobUrl(b); }).catch(() => {});
    const file = name + '.png';
    maps.append(h('figure', {}, img, h('figcaption', {}, name + ' ',
      h('button', { type: 'button', class: 'link', onclick: () => download(path, id + '-' + file, downloads) }, 'download'))));
  }

  let viewer;
  try {
    viewer = new RelightViewer(canvas);
    const bitmaps = Object.fromEntries(await Promise.all(MAPS.map(async (m) => [m, await loadMapBitmap(blobs[m])])));
    viewer.setMaps(bitmaps);
  } catch (e) {
    canvas.replaceWith(problemBox(e));
    return;
  }
  if (route.stale()) return;

  let pending = false;
  const redraw = () => {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      if (!canvas.isConnected) return;
      if (viewer.draw() && window.flashmat.firstFrameMs === null) window.flashmat.firstFrameMs = performance.now();
    });
  };
  const fit = () => {
    const side = Math.min(1024, Math.round(canvas.clientWidth * (window.devicePixelRatio || 1)));
    if (side > 0 && (canvas.width !== side || canvas.height !== side)) {
      canvas.width = side;
      canvas.height = side;
    }
    redraw();
  };
  const moveLight = (e) => {
    const [x, y] = viewer.planePoint(e.clientX, e.clientY);
    viewer.light = [x, y, Number(height.value)];
    redraw();
  };
  canvas.addEventListener('pointermove', moveLight);
  canvas.addEventListener('pointerdown', (e) => { canvas.setPointerCapture(e.pointerId); moveLight(e); });
  tiles.addEventListener('change', () => { viewer.tiles = Number(tiles.value); redraw(); });
  height.addEventListener('input', () => { viewer.light = [viewer.light[0], viewer.light[1], Number(height.value)]; redraw(); });
  reset.addEventListener('click', () => {
    height.value = CAPTURE_DISTANCE.toFixed(2);
    viewer.light = [0, 0, CAPTURE_DISTANCE];
    redraw();
  });
  new ResizeObserver(fit).observe(canvas);
  fit();
  window.flashmat.viewer = viewer;
}

async function remove(id, status) {
  if (!confirm('Delete this capture and its maps?')) return;
  try {
    await api('/v1/captures/' + id, { method: 'DELETE' });
    location.hash = '#/gallery';
  } catch (e) {
    status.replaceChildren(problemBox(e));
  }
}

// ---- Router --------------------------------------------------------------------------------------

let routeSerial = 0;
function show() {
  for (const url of pageUrls) URL.revokeObjectURL(url);
  pageUrls = [];
  window.flashmat.viewer = null;
  const serial = ++routeSerial;
  const [path, query] = (location.hash.replace(/^#/, '') || '/capture').split('?');
  const route = { query: new URLSearchParams(query || ''), stale: () => serial !== routeSerial };
  const main = document.getElementById('page');
  const parts = path.split('/').filter(Boolean);
  const page = parts[0] || 'capture';
  document.querySelectorAll('nav a').forEach((a) => a.classList.toggle('active', a.dataset.page === page));
  const run = page === 'gallery' ? galleryPage(main, route)
    : page === 'captures' && parts[1] ? materialPage(main, route, parts[1])
      : capturePage(main, route);
  Promise.resolve(run).catch((e) => main.replaceChildren(problemBox(e)));
}

// For tests and the curious: the viewer of the open material page and first-frame timing.
window.flashmat = { viewer: null, firstFrameMs: null };
setUpKeyDialog();
window.addEventListener('hashchange', show);
show();
