// The web page of `ilmshade export OUT.html`: the terrain's GLB, embedded in the page, drawn with
// three.js (vendored, inlined through the page's import map) and relit per pixel with the
// renderer's equation (src/ilmshade/render3d/shaders/terrain.glsl):
//
//   d = 1 - ILM, or stretched: clamp((1 - ILM - low) / (high - low), 0, 1)
//   I = max(0, N . L) * max(0, 1 - s * d) ; colour = ramp(height) * I
//
// N is the vertex normal (Horn's), ILM the vertex attribute _ILM, L the unit vector towards the
// light from its azimuth (degrees clockwise from north) and altitude. s = 0 switches the ILM off.
// URL parameters: ilm=on|off, azimuth=DEG, altitude=DEG, colors=relit|baked, panel=off|open.
// The controls start folded to one line (the title) above the terrain's corner; C or a click opens them.
// Nothing is fetched from the network.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const config = JSON.parse(document.getElementById('ilmshade-config').textContent);
const query = new URLSearchParams(window.location.search);

function numberParameter(name, fallback) {
  const value = parseFloat(query.get(name));
  return Number.isFinite(value) ? value : fallback;
}

const state = {
  ilm: query.has('ilm') ? !['off', '0', 'false', 'no'].includes(query.get('ilm').toLowerCase()) : true,
  azimuth: ((numberParameter('azimuth', config.light[0]) % 360) + 360) % 360,
  altitude: Math.min(90, Math.max(0, numberParameter('altitude', config.light[1]))),
  colors: query.get('colors') === 'baked' ? 'baked' : 'relit',
};

// Towards the light, in glTF's axes (east, up, south): ilmshade.kernels.horn.light_vector.
function lightVector(azimuth, altitude) {
  const a = THREE.MathUtils.degToRad(azimuth);
  const h = THREE.MathUtils.degToRad(altitude);
  const flat = altitude === 90 ? 0.0 : Math.cos(h);
  const up = altitude === 90 ? 1.0 : Math.sin(h);
  return new THREE.Vector3(Math.sin(a) * flat, up, -Math.cos(a) * flat);
}

const VERTEX = `
precision highp float;
uniform mat4 modelMatrix;
uniform mat4 modelViewMatrix;
uniform mat4 projectionMatrix;
in vec3 position;
in vec3 normal;
in float _ilm;
in vec3 color;
in vec2 uv;
out vec3 v_normal;
out float v_ilm;
out float v_height;
out vec3 v_color;
out vec2 v_uv;
void main() {
  // A quantised asset's node scales its integer positions uniformly: directions are kept.
  v_normal = normal;
  v_ilm = _ilm;
  v_height = (modelMatrix * vec4(position, 1.0)).y;
  v_color = color;
  v_uv = uv;
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`;

const FRAGMENT = `
precision highp float;
uniform vec3 light;            // unit vector towards the light
uniform float ilm_strength;    // 0 = ILM off
uniform bool ilm_stretched;
uniform vec2 ilm_stretch;
uniform vec2 height_range;     // heights (times z_factor) at the ends of the ramp
uniform sampler2D ramp;
uniform float ramp_size;
uniform int mode;              // 0 relit, ramp colour; 1 relit, flat colour; 2 baked COLOR_0; 3 baked texture
uniform vec3 flat_color;
uniform float base_ambient;    // the base (mode 1): flat_color * (a + (1 - a) * lambert), no ILM
uniform sampler2D shading_map;
in vec3 v_normal;
in float v_ilm;
in float v_height;
in vec3 v_color;
in vec2 v_uv;
out vec4 f_color;
vec3 to_srgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}
void main() {
  if (mode == 2) { f_color = vec4(to_srgb(v_color), 1.0); return; }
  if (mode == 3) { f_color = vec4(texture(shading_map, v_uv).rgb, 1.0); return; }
  vec3 n = normalize(v_normal);
  float lambert = max(dot(n, light), 0.0);
  if (mode == 1) { f_color = vec4(flat_color * (base_ambient + (1.0 - base_ambient) * lambert), 1.0); return; }
  float darkening = 1.0 - v_ilm;
  if (ilm_stretched) {
    darkening = clamp((darkening - ilm_stretch.x) / (ilm_stretch.y - ilm_stretch.x), 0.0, 1.0);
  }
  float level = max(0.0, 1.0 - ilm_strength * darkening);
  float span = height_range.y - height_range.x;
  float t = span > 0.0 ? clamp((v_height - height_range.x) / span, 0.0, 1.0) : 0.0;
  vec3 color = texture(ramp, vec2((t * (ramp_size - 1.0) + 0.5) / ramp_size, 0.5)).rgb;
  f_color = vec4(color * lambert * level, 1.0);
}`;

function base64Bytes(text) {
  const binary = atob(text);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
  return bytes;
}

function fail(error) {
  window.ilmshadeError = String(error && error.message ? error.message : error);
  const box = document.getElementById('message');
  box.textContent = 'The terrain could not be shown: ' + window.ilmshadeError;
  box.hidden = false;
}

THREE.ColorManagement.enabled = false; // the shading's numbers go to the screen as they are

let renderer;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (error) {
  fail('this browser has no WebGL 2 (' + error.message + ')');
  throw error;
}
renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.setSize(window.innerWidth, window.innerHeight);
document.body.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(...config.background);

const rampBytes = base64Bytes(config.ramp);
const rampTexture = new THREE.DataTexture(rampBytes, config.rampSize, 1, THREE.RGBAFormat, THREE.UnsignedByteType);
rampTexture.minFilter = THREE.LinearFilter;
rampTexture.magFilter = THREE.LinearFilter;
rampTexture.needsUpdate = true;

const uniforms = {
  light: { value: lightVector(state.azimuth, state.altitude) },
  ilm_strength: { value: state.ilm ? config.strength : 0.0 },
  ilm_stretched: { value: config.stretch !== null },
  ilm_stretch: { value: new THREE.Vector2(...(config.stretch || [0, 1])) },
  height_range: { value: new THREE.Vector2(...config.heightRange) },
  ramp: { value: rampTexture },
  ramp_size: { value: config.rampSize },
  base_ambient: { value: config.baseAmbient },
};

const materials = [];
function material(mode, flatColor, map) {
  const made = new THREE.RawShaderMaterial({
    glslVersion: THREE.GLSL3,
    vertexShader: VERTEX,
    fragmentShader: FRAGMENT,
    uniforms: {
      ...uniforms,
      mode: { value: mode },
      flat_color: { value: new THREE.Color(...flatColor) },
      shading_map: { value: map || rampTexture },
    },
  });
  made.userData = { relit: mode, baked: map ? 3 : 2 };
  materials.push(made);
  return made;
}

const camera = new THREE.PerspectiveCamera(config.camera.fov, window.innerWidth / window.innerHeight, 1, 2);
const controls = new OrbitControls(camera, renderer.domElement);

// Near and far planes hold the scene's sphere wherever the camera is (OrbitCamera.clip_planes).
function fitClipPlanes() {
  const distance = camera.position.distanceTo(controls.target);
  const r = config.camera.radius;
  const far = distance + 2.0 * r;
  camera.near = Math.max(distance - 1.5 * r, far * 1e-4);
  camera.far = far;
  camera.updateProjectionMatrix();
}

function render() {
  for (const m of materials) m.uniforms.mode.value = state.colors === 'baked' ? m.userData.baked : m.userData.relit;
  uniforms.light.value.copy(lightVector(state.azimuth, state.altitude));
  uniforms.ilm_strength.value = state.ilm ? config.strength : 0.0;
  fitClipPlanes();
  renderer.render(scene, camera);
}

function placeCamera() {
  const eye = new THREE.Vector3(...config.camera.eye);
  const target = new THREE.Vector3(...config.camera.target);
  // Framed for a 4:3 view; a narrower window moves back so the terrain still fits across.
  const narrower = Math.max(1.0, config.camera.aspect / (window.innerWidth / window.innerHeight));
  eye.sub(target).multiplyScalar(narrower).add(target);
  camera.up.set(0, 1, 0);
  camera.position.copy(eye);
  controls.target.copy(target);
  camera.lookAt(target);
  controls.update();
  controls.saveState();
}

// --- the controls ---------------------------------------------------------------------------
const panel = document.getElementById('panel');
panel.hidden = query.get('panel') === 'off';
panel.open = query.get('panel') === 'open';
const ilmBox = document.getElementById('ilm');
const azimuthInput = document.getElementById('azimuth');
const altitudeInput = document.getElementById('altitude');
const colorsInput = document.getElementById('colors');

function showState() {
  ilmBox.checked = state.ilm;
  azimuthInput.value = state.azimuth;
  altitudeInput.value = state.altitude;
  colorsInput.value = state.colors;
  document.getElementById('azimuth-value').textContent = `${Math.round(state.azimuth)}°`;
  document.getElementById('altitude-value').textContent = `${Math.round(state.altitude)}°`;
  const relit = state.colors === 'relit';
  ilmBox.disabled = azimuthInput.disabled = altitudeInput.disabled = !relit;
}

function update() {
  showState();
  render();
}

ilmBox.addEventListener('change', () => { state.ilm = ilmBox.checked; update(); });
azimuthInput.addEventListener('input', () => { state.azimuth = parseFloat(azimuthInput.value); update(); });
altitudeInput.addEventListener('input', () => { state.altitude = parseFloat(altitudeInput.value); update(); });
colorsInput.addEventListener('change', () => { state.colors = colorsInput.value; update(); });
window.addEventListener('keydown', (event) => {
  if (event.target instanceof HTMLInputElement || event.target instanceof HTMLSelectElement) return;
  const key = event.key;
  if (key === 'i' || key === 'I') state.ilm = !state.ilm;
  else if (key === 'ArrowLeft') state.azimuth = (state.azimuth + 345) % 360;
  else if (key === 'ArrowRight') state.azimuth = (state.azimuth + 15) % 360;
  else if (key === 'ArrowUp') state.altitude = Math.min(90, state.altitude + 5);
  else if (key === 'ArrowDown') state.altitude = Math.max(0, state.altitude - 5);
  else if (key === 'b' || key === 'B') state.colors = state.colors === 'baked' ? 'relit' : 'baked';
  else if (key === 'r' || key === 'R') controls.reset();
  else if (key === 'c' || key === 'C') panel.open = !panel.open;
  else return;
  event.preventDefault();
  update();
});
window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  renderer.setSize(window.innerWidth, window.innerHeight);
  render();
});
controls.addEventListener('change', render);

// --- the terrain ----------------------------------------------------------------------------
const glb = base64Bytes(document.getElementById('ilmshade-glb').textContent.trim());
new GLTFLoader().parse(glb.buffer, '', (gltf) => {
  gltf.scene.traverse((object) => {
    if (!object.isMesh) return;
    const map = object.material.map || null;
    if (map) {
      map.colorSpace = THREE.NoColorSpace; // shade's bytes, shown as they are
      map.needsUpdate = true;
    }
    object.material = object.material.name === 'base'
      ? material(1, config.baseColor, null)
      : material(0, [1, 1, 1], map);
    object.frustumCulled = false;
  });
  scene.add(gltf.scene);
  placeCamera();
  update();
  requestAnimationFrame(() => {
    render();
    document.documentElement.dataset.ready = 'true';
    window.ilmshadeReadyMs = performance.now(); // the load time, for benchmarks/bench_export.py
    window.ilmshadeReady = true;
  });
}, fail);
