// multigrasp viewer: load a cloud (file or shipped sample), plan it with POST /v1/grasps
// (include_geometry), draw the cloud and every posed hand, list the grasps by rank.
// Served at /viewer, or inlined by `multigrasp plan --html` (the data then sits in #mg-data).
// Everything is in the cloud's (camera) frame, metres: OpenCV axes, x right, y down, z forward.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/OrbitControls.js';
import { PLYLoader } from 'three/addons/PLYLoader.js';
import { PCDLoader } from 'three/addons/PCDLoader.js';

const $ = (id) => document.getElementById(id);
const HAND_COLOR = 0x8fa3b8;
const PICK_COLOR = 0xff8c1a;
const BACKGROUND = 0x1b1f24;

const state = { points: null, file: null, fileName: '', body: null, selected: -1, hands: [] };

// ------------------------------------------------------------------------------ the 3D view
const canvas = $('view');
// preserveDrawingBuffer lets a test (or a user's screenshot tool) read the pixels back.
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(BACKGROUND);
const camera = new THREE.PerspectiveCamera(50, 1, 0.005, 20);
camera.up.set(0, -1, 0); // the depth camera's y points down: start from its own view
camera.position.set(0, 0, 0);
scene.add(camera);
const light = new THREE.DirectionalLight(0xffffff, 2.0);
light.position.set(0.3, -0.5, -1);
camera.add(light); // the light moves with the eye, so the side in view is always lit
scene.add(new THREE.AmbientLight(0xffffff, 0.9));
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 0, 0.6);
controls.addEventListener('change', render);

const cloudLayer = new THREE.Group();
const handLayer = new THREE.Group();
const frameLayer = new THREE.Group();
scene.add(cloudLayer, handLayer, frameLayer);

const handMaterial = new THREE.MeshStandardMaterial({
  color: HAND_COLOR, transparent: true, opacity: 0.22, depthWrite: false, roughness: 0.8,
});
const pickMaterial = new THREE.MeshStandardMaterial({ color: PICK_COLOR, roughness: 0.55 });

function render() { renderer.render(scene, camera); }

function resize() {
  const el = $('stage');
  const w = Math.max(el.clientWidth, 1), h = Math.max(el.clientHeight, 1);
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  render();
}
new ResizeObserver(resize).observe($('stage'));

function clear(group) {
  for (const child of [...group.children]) {
    group.remove(child);
    child.traverse((o) => { if (o.geometry) o.geometry.dispose(); });
  }
}

// Points coloured by depth (near: warm, far: cool), so shape reads without lighting.
function showCloud(points) {
  clear(cloudLayer);
  const n = points.length / 3;
  let zmin = Infinity, zmax = -Infinity;
  const centre = [0, 0, 0];
  for (let i = 0; i < n; i++) {
    const z = points[3 * i + 2];
    zmin = Math.min(zmin, z); zmax = Math.max(zmax, z);
    centre[0] += points[3 * i]; centre[1] += points[3 * i + 1]; centre[2] += z;
  }
  const colors = new Float32Array(points.length);
  const c = new THREE.Color();
  for (let i = 0; i < n; i++) {
    const t = (points[3 * i + 2] - zmin) / Math.max(zmax - zmin, 1e-6);
    c.setHSL(0.08 + 0.5 * t, 0.55, 0.62 - 0.25 * t);
    colors.set([c.r, c.g, c.b], 3 * i);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(points, 3));
  g.setAttribute('color', new THREE.BufferAttribute(colors, 3));
  const m = new THREE.PointsMaterial({ size: 2, sizeAttenuation: false, vertexColors: true });
  cloudLayer.add(new THREE.Points(g, m));
  if (n) {
    controls.target.set(centre[0] / n, centre[1] / n, centre[2] / n);
    // Oblique to the depth camera's view (45° about its x axis), so the hands above the
    // objects do not hide them.
    const d = controls.target.length();
    camera.position.copy(controls.target).add(new THREE.Vector3(0, 0.7 * d, -0.7 * d));
    camera.lookAt(controls.target);
    controls.update();
  }
  render();
}

const Y = new THREE.Vector3(0, 1, 0);

// One grasp's posed collision primitives (planning/response.py: geometry_list).
function handMeshes(primitives) {
  const group = new THREE.Group();
  for (const p of primitives) {
    let mesh;
    if (p.type === 'capsule') {
      const a = new THREE.Vector3(...p.a), b = new THREE.Vector3(...p.b);
      const axis = b.clone().sub(a);
      const len = axis.length();
      mesh = new THREE.Mesh(new THREE.CapsuleGeometry(p.radius, len, 4, 12), handMaterial);
      mesh.position.copy(a.clone().add(b).multiplyScalar(0.5));
      if (len > 1e-9) mesh.quaternion.setFromUnitVectors(Y, axis.normalize());
    } else if (p.type === 'box') {
      const [hx, hy, hz] = p.half_extents;
      mesh = new THREE.Mesh(new THREE.BoxGeometry(2 * hx, 2 * hy, 2 * hz), handMaterial);
      const R = p.rotation, c = p.center;
      mesh.matrixAutoUpdate = false;
      mesh.matrix.set(R[0][0], R[0][1], R[0][2], c[0], R[1][0], R[1][1], R[1][2], c[1],
        R[2][0], R[2][1], R[2][2], c[2], 0, 0, 0, 1);
    } else {
      continue;
    }
    group.add(mesh);
  }
  return group;
}

function poseMatrix(pose) {
  const R = pose.rotation, t = pose.position;
  return new THREE.Matrix4().set(R[0][0], R[0][1], R[0][2], t[0], R[1][0], R[1][1], R[1][2], t[1],
    R[2][0], R[2][1], R[2][2], t[2], 0, 0, 0, 1);
}

function showHands(grasps) {
  clear(handLayer);
  grasps.forEach((g, i) => {
    const group = g.geometry ? handMeshes(g.geometry) : new THREE.Group();
    group.userData.index = i;
    handLayer.add(group);
  });
}

function approachOf(g) { return g.grasp_pose.rotation.map((row) => row[0]); }

function select(index) {
  const grasps = state.body ? state.body.grasps : [];
  state.selected = index;
  handLayer.children.forEach((group, i) => {
    group.traverse((o) => { if (o.isMesh) o.material = i === index ? pickMaterial : handMaterial; });
    group.renderOrder = i === index ? 1 : 0;
  });
  for (const li of $('grasps').children) {
    const on = Number(li.dataset.graspIndex) === index;
    li.classList.toggle('selected', on);
    li.setAttribute('aria-selected', String(on));
  }
  clear(frameLayer);
  const g = grasps[index];
  if (g) {
    const o = new THREE.Vector3(...g.grasp_pose.position);
    const R = g.grasp_pose.rotation;
    const axes = [[R[0][0], R[1][0], R[2][0], 0xff3b30], [R[0][1], R[1][1], R[2][1], 0x34c759]];
    for (const [x, y, z, color] of axes) {
      frameLayer.add(new THREE.ArrowHelper(new THREE.Vector3(x, y, z), o, 0.06, color, 0.012, 0.006));
    }
    if (!g.geometry) {
      const marker = new THREE.AxesHelper(0.03);
      marker.matrixAutoUpdate = false;
      marker.matrix.copy(poseMatrix(g.grasp_pose));
      frameLayer.add(marker);
    }
  }
  document.body.dataset.selected = String(index);
  render();
}

function fmt(v, digits = 3) { return Number(v).toFixed(digits); }

function showList(body) {
  const ol = $('grasps');
  ol.replaceChildren();
  body.grasps.forEach((g, i) => {
    const li = document.createElement('li');
    li.dataset.graspIndex = String(i);
    li.tabIndex = 0;
    const a = approachOf(g).map((v) => fmt(v, 2)).join(' ');
    const width = g.width !== undefined ? `w ${fmt(1000 * g.width, 0)} mm` : '';
    // Text nodes only: names come from hand profiles, which a request may send inline.
    const rank = document.createElement('span');
    rank.className = 'rank';
    rank.textContent = `#${g.rank}`;
    const where = document.createElement('span');
    where.className = 'muted';
    where.textContent = `approach [${a}] · at [${g.grasp_pose.position.map((v) => fmt(v)).join(' ')}]`;
    li.append(rank, ` ${g.grasp_type} · score ${fmt(g.score)} · ${width}`,
      document.createElement('br'), where);
    li.addEventListener('click', () => select(i));
    li.addEventListener('keydown', (e) => { if (e.key === 'Enter') select(i); });
    ol.appendChild(li);
  });
}

function setStatus(text, error = false) {
  const el = $('status');
  el.textContent = text;
  el.classList.toggle('error', error);
}

function showPlan(body) {
  state.body = body;
  showHands(body.grasps);
  showList(body);
  const t = body.timing_ms ? `${fmt(body.timing_ms.total, 0)} ms` : '';
  let text = `${body.grasps.length} grasps · ${body.hand} · ranking ${body.models.ranking} · ${t}`;
  if (!body.grasps.length) {
    text = `no grasp (${body.models.ranking})`;
    for (const d of body.diagnostics || []) {
      text += `\n• ${d.message}${d.count !== undefined && d.count !== null ? ` (${d.count})` : ''}`;
    }
  }
  setStatus(text);
  select(body.grasps.length ? 0 : -1);
  document.body.dataset.status = 'planned';
}

// ---------------------------------------------------------------------------- cloud files
// .npy: a version 1-3 header then row-major little-endian float32/float64 N×3 (or N×6).
function parseNpy(buffer) {
  const bytes = new Uint8Array(buffer);
  if (bytes[0] !== 0x93 || String.fromCharCode(...bytes.slice(1, 6)) !== 'NUMPY') {
    throw new Error('not a .npy file');
  }
  const major = bytes[6];
  const view = new DataView(buffer);
  const hlen = major === 1 ? view.getUint16(8, true) : view.getUint32(8, true);
  const start = major === 1 ? 10 : 12;
  const header = new TextDecoder().decode(bytes.slice(start, start + hlen));
  const descr = /'descr':\s*'([^']+)'/.exec(header)?.[1];
  const shape = /'shape':\s*\(([^)]*)\)/.exec(header)?.[1].split(',').filter((s) => s.trim()).map(Number);
  if (/'fortran_order':\s*True/.test(header)) throw new Error('.npy in Fortran order');
  if (!shape || shape.length !== 2 || ![3, 6].includes(shape[1])) {
    throw new Error(`.npy cloud must be N×3 or N×6, got (${shape})`);
  }
  const offset = start + hlen;
  const data = descr === '<f4' ? new Float32Array(buffer.slice(offset))
    : descr === '<f8' ? new Float64Array(buffer.slice(offset)) : null;
  if (!data) throw new Error(`.npy dtype ${descr}: the viewer reads <f4 and <f8`);
  const [n, cols] = shape;
  const out = new Float32Array(3 * n);
  for (let i = 0; i < n; i++) for (let k = 0; k < 3; k++) out[3 * i + k] = data[cols * i + k];
  return out;
}

function parseCloud(name, buffer) {
  const ext = name.slice(name.lastIndexOf('.')).toLowerCase();
  if (ext === '.npy') return parseNpy(buffer);
  if (ext === '.ply') return new PLYLoader().parse(buffer).getAttribute('position').array;
  if (ext === '.pcd') return new PCDLoader().parse(buffer).geometry.getAttribute('position').array;
  throw new Error(`${name}: the viewer reads .ply, .pcd and .npy`);
}

function setCloud(name, buffer) {
  const points = parseCloud(name, buffer);
  state.points = points instanceof Float32Array ? points : new Float32Array(points);
  state.file = buffer;
  state.fileName = name;
  state.body = null;
  $('grasps').replaceChildren();
  clear(handLayer); clear(frameLayer);
  showCloud(state.points);
  $('cloud-info').textContent = `${name}: ${state.points.length / 3} points`;
  $('plan').disabled = false;
  setStatus('');
}

function setPose(pose) {
  $('pose').value = pose ? JSON.stringify(pose) : '';
}

async function readFiles(files) {
  try {
    for (const f of files) {
      if (f.name.toLowerCase().endsWith('.json')) {
        const data = JSON.parse(await f.text());
        setPose(Array.isArray(data) ? data : data.camera_pose);
      }
    }
    const cloud = [...files].find((f) => !f.name.toLowerCase().endsWith('.json'));
    if (cloud) {
      if (![...files].some((f) => f.name.toLowerCase().endsWith('.json'))) setPose(null);
      setCloud(cloud.name, await cloud.arrayBuffer());
    }
  } catch (err) {
    setStatus(String(err.message || err), true);
  }
}

// ---------------------------------------------------------------------------- the service
const api = (path) => new URL(path, document.baseURI).toString();

function authHeaders() {
  const token = $('token').value.trim();
  return token ? { Authorization: `Bearer ${token}` } : {};
}

async function loadSample() {
  const name = $('sample').value;
  if (!name) return;
  setStatus(`loading ${name} …`);
  try {
    const [ply, pose] = await Promise.all([
      fetch(api(`samples/${name}.ply`)).then((r) => { if (!r.ok) throw new Error(`${r.status}`); return r.arrayBuffer(); }),
      fetch(api(`samples/${name}.json`)).then((r) => r.json()),
    ]);
    setCloud(`${name}.ply`, ply);
    setPose(pose.camera_pose);
  } catch (err) {
    setStatus(`could not load sample ${name}: ${err.message || err}`, true);
  }
}

function planParams() {
  const params = {
    hand: $('hand').value || 'inspire',
    top_k: Number($('top-k').value) || 10,
    mode: $('mode').value,
    collision_check: $('collision').checked,
    include_geometry: true,
  };
  const minScore = $('min-score').value.trim();
  if (minScore !== '') params.min_score = Number(minScore);
  const pose = $('pose').value.trim();
  if (pose) {
    const parsed = JSON.parse(pose);
    params.camera_pose = Array.isArray(parsed) ? parsed : parsed.camera_pose;
  }
  return params;
}

async function plan() {
  if (!state.file) return;
  let params;
  try { params = planParams(); } catch (err) { setStatus(`camera_pose: ${err.message}`, true); return; }
  // The original file goes up as is: the service's own readers decide what the cloud is.
  const form = new FormData();
  form.append('cloud', new Blob([state.file]), state.fileName);
  form.append('params', JSON.stringify(params));
  $('plan').disabled = true;
  document.body.dataset.status = 'planning';
  setStatus('planning …');
  try {
    const r = await fetch(api('../v1/grasps'), { method: 'POST', body: form, headers: authHeaders() });
    const body = await r.json().catch(() => null);
    if (!r.ok) {
      if (r.status === 401) $('auth').hidden = false;
      const detail = body && body.detail ? body.detail : r.statusText;
      setStatus(`${r.status} ${body && body.code ? body.code : ''}: ${detail}`, true);
      document.body.dataset.status = 'error';
      return;
    }
    showPlan(body);
  } catch (err) {
    setStatus(`request failed: ${err.message || err}`, true);
    document.body.dataset.status = 'error';
  } finally {
    $('plan').disabled = false;
  }
}

function fillSelect(el, items) {
  el.replaceChildren(...items.map(([value, text]) => {
    const o = document.createElement('option');
    o.value = value; o.textContent = text;
    return o;
  }));
}

async function startServed() {
  const config = await fetch(api('config.json')).then((r) => r.json());
  $('auth').hidden = !config.token_required;
  fillSelect($('sample'), config.samples.map((s) => [s.name, `${s.name}: ${s.description}`]));
  fillSelect($('hand'), config.hands.map((h) => [h, h]));
  $('load-sample').addEventListener('click', loadSample);
  $('plan').addEventListener('click', plan);
  $('file').addEventListener('change', (e) => readFiles(e.target.files));
  const drop = $('drop');
  drop.addEventListener('dragover', (e) => { e.preventDefault(); drop.classList.add('over'); });
  drop.addEventListener('dragleave', () => drop.classList.remove('over'));
  drop.addEventListener('drop', (e) => {
    e.preventDefault(); drop.classList.remove('over');
    readFiles(e.dataTransfer.files);
  });
  document.body.dataset.status = 'ready';
}

function b64ToFloat32(text) {
  const bin = atob(text);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Float32Array(bytes.buffer);
}

function startStandalone(data) {
  document.body.classList.add('standalone');
  state.points = b64ToFloat32(data.points_b64);
  showCloud(state.points);
  $('cloud-info').textContent = `${data.name}: ${state.points.length / 3} points shown`;
  showPlan(data.body);
}

const embedded = document.getElementById('mg-data');
if (embedded) {
  startStandalone(JSON.parse(embedded.textContent));
} else {
  startServed().catch((err) => setStatus(`viewer start failed: ${err.message || err}`, true));
}
resize();
window.multigraspViewer = { state, select, render };
